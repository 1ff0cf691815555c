"""Fixtures for the SITL tests: skip where the binaries are absent, plan with the real CLI."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.sitl.harness import ROOT, gcs_planner_command, missing_binaries

DATA = ROOT / "tests" / "data" / "sitl"


def requires(*binaries: str) -> pytest.MarkDecorator:
    """skipif the named SITL executables are not in the SITL directory (with the reason)."""
    reason = missing_binaries(binaries)
    return pytest.mark.skipif(reason is not None, reason=reason or "")


def plan_scenario(scenario: Path | dict, out: Path, *extra: str) -> dict:
    """`gcs-planner plan SCENARIO --out OUT --no-plot` (the real command); its plan.json."""
    if isinstance(scenario, dict):
        path = out.with_name(out.name + "-scenario.json")
        path.write_text(json.dumps(scenario))
        scenario = path
    done = subprocess.run([*gcs_planner_command(), "plan", str(scenario), "--out", str(out),
                           "--no-plot", *extra], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, f"gcs-planner plan exited {done.returncode}:\n" \
                                 f"{done.stdout}{done.stderr}"
    return json.loads((out / "plan.json").read_text())


@pytest.fixture
def sitl_scenario():
    def load(name: str) -> dict:
        return json.loads((DATA / f"{name}.json").read_text())
    return load
