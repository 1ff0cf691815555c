"""Fixtures for the SITL tests: skip where the binaries are absent; the bundled scenarios."""

from __future__ import annotations

import json

import pytest

from tests.sitl.harness import ROOT, missing_binaries

DATA = ROOT / "tests" / "data" / "sitl"


def requires(*binaries: str) -> pytest.MarkDecorator:
    """skipif the named SITL executables are not in the SITL directory (with the reason)."""
    reason = missing_binaries(binaries)
    return pytest.mark.skipif(reason is not None, reason=reason or "")


def sitl_scenario(name: str) -> dict:
    """tests/data/sitl/<name>.json as a dict."""
    return json.loads((DATA / f"{name}.json").read_text())
