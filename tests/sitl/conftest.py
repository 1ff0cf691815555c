"""Fixtures for the SITL tests: skip where the binaries are absent; the bundled scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.sitl.harness import ROOT, missing_binaries, run_plan

DATA = ROOT / "tests" / "data" / "sitl"


def requires(*binaries: str) -> pytest.MarkDecorator:
    """skipif the named SITL executables are not in the SITL directory (with the reason)."""
    reason = missing_binaries(binaries)
    return pytest.mark.skipif(reason is not None, reason=reason or "")


def load_sitl_scenario(name: str) -> dict:
    """tests/data/sitl/<name>.json as a dict."""
    return json.loads((DATA / f"{name}.json").read_text())


@pytest.fixture
def sitl_scenario():
    """`load_sitl_scenario` as a fixture."""
    return load_sitl_scenario


def plan_scenario(scenario: Path | dict, out: Path, *extra: str) -> dict:
    """`gcs-planner plan SCENARIO --out OUT --no-plot` (the real command); its plan.json.
    A dict is written next to `out` first."""
    if isinstance(scenario, dict):
        path = out.with_name(out.name + "-scenario.json")
        path.write_text(json.dumps(scenario))
        scenario = path
    return run_plan(Path(scenario), out, *extra)
