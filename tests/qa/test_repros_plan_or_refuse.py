"""Every QA repro (tests/data/qa/) plans feasible on its exported missions, or is
refused when read with the reason (a field and a number)."""

from pathlib import Path

import pytest

from api.pipeline import run_pipeline
from gcs_planner.scenario import ScenarioError, load_scenario

DATA = Path(__file__).resolve().parents[1] / "data" / "qa"
# The repros refused at input, and what the refusal must say.
REFUSED = {
    "gap-refuse": "the time windows cannot meet: long arrives no earlier than",
    "uphill-start": "faster than a fixed-wing takeoff climbs",
}


@pytest.mark.parametrize("path", sorted(DATA.glob("*.json")), ids=lambda p: p.stem)
def test_a_repro_plans_feasibly_or_is_refused_with_the_reason(path):
    if path.stem in REFUSED:
        with pytest.raises(ScenarioError, match=REFUSED[path.stem]):
            load_scenario(path)
        return
    output = run_pipeline(load_scenario(path), plot=False)
    ver = output.result.verification
    assert ver.feasible, ver.reasons
    assert all(v.max_turn_need <= 1.0 + 1e-3 for v in ver.uavs)


def test_the_zigzag_repro_holds_instead_of_padding():
    output = run_pipeline(load_scenario(DATA / "repro-zigzag-padding.json"), plot=False)
    short = next(u for u in output.result.uavs if u.id == "short")
    assert short.length_m < 20_000.0  # 18.2 km straight; was 84 km of 159 deg zig-zags
    assert output.missions.mission("short").loiter_s > 2000.0
    assert output.result.verification.arrival_spread_s < 1.0
