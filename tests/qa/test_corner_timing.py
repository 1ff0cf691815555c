"""QA: a plane cuts the corners of a zig-zag and arrives early. The timing model flies
each corner on its arc (term 6), so the speeds absorb it and the fleet stays in step;
a corner tighter than the bank allows is infeasible, with the numbers."""

import copy
import json
from pathlib import Path

import pytest

from gcs_planner.scenario import parse_scenario
from gcs_planner.verification import verify_tracks
from mission_export.missions import build_missions

ROOT = Path(__file__).resolve().parents[2]
CASE1 = json.loads((ROOT / "scenarios" / "paper-case1.json").read_text())


def _scenario(vehicle_type="fixed_wing"):
    doc = copy.deepcopy(CASE1)
    doc["terrain"]["peaks"] = []
    doc["fleet"] = [{"id": "z", "start": [5, 5, 0], "target": [45, 5, 100],
                     "speed_mps": [40, 60], "safe_height_m": 50},
                    {"id": "s", "start": [5, 45, 0], "target": [45, 45, 100],
                     "speed_mps": [40, 60], "safe_height_m": 50}]
    doc["mission"] = {"vehicle_type": vehicle_type}
    if vehicle_type == "multirotor":
        for uav in doc["fleet"]:
            uav["speed_mps"] = [8, 15]
    return parse_scenario(doc)


STRAIGHTISH = [[5, 5, 0], [15, 6, 100], [25, 5, 100], [35, 6, 100], [45, 5, 100]]
# legs of ~5 km with 150 deg heading changes: what an optimizer padding a short path makes
ZIGZAG = [[5, 5, 0], [15, 6, 100], [11, 7.5, 100], [21, 9, 100], [17, 10.5, 100],
          [27, 12, 100], [45, 5, 100]]
STRAIGHT_NORTH = [[x, y + 40, z] for x, y, z in STRAIGHTISH]


def _arc_saving_s(scenario, paths, uav_id):
    """How much earlier the mission's timing has uav_id arrive for flying its corners
    on their arcs: the same missions timed through every vertex (no bank limit)."""
    import dataclasses

    from gcs_planner.vehicles import FIXED_WING

    through = dataclasses.replace(FIXED_WING, bank_limit_deg=None)
    a = build_missions(scenario, paths).mission(uav_id)
    b = build_missions(scenario, paths, profile=through).mission(uav_id)
    # at the same command, how much longer the through-the-vertex timing flies
    return (b.track.times_s[-1] - b.track.times_s[1]) * b.speed_mps / a.speed_mps \
        - (a.track.times_s[-1] - a.track.times_s[1])


def test_gentle_corners_cost_under_a_second():
    sc = _scenario()
    paths = {"z": STRAIGHTISH, "s": STRAIGHT_NORTH}
    assert 0.0 < _arc_saving_s(sc, paths, "z") < 1.0


def test_a_zigzag_is_timed_on_its_arcs_and_stays_synchronised():
    sc = _scenario()
    paths = {"z": ZIGZAG, "s": STRAIGHT_NORTH}
    assert _arc_saving_s(sc, paths, "z") > 10 * sc.limits.max_arrival_spread_s
    ms = build_missions(sc, paths)
    assert ms.arrival_spread_s < 0.1
    ver = verify_tracks(sc, [m.track for m in ms.missions])
    assert ver.feasible, ver.reasons  # its 150 deg turns fit its ~4 km legs


def test_a_corner_tighter_than_the_bank_allows_is_infeasible_with_the_numbers():
    sc = _scenario()
    # the same zig-zag shrunk to legs of ~0.4 km: no 150 deg turn fits at 40-60 m/s
    tight = [[5, 5, 0], [15, 6, 100], [14.6, 6.15, 100], [15.6, 6.3, 100],
             [15.2, 6.45, 100], [27, 12, 100], [45, 5, 100]]
    ms = build_missions(sc, {"z": tight, "s": STRAIGHT_NORTH})
    ver = verify_tracks(sc, [m.track for m in ms.missions])
    turns = [r for r in ver.reasons if "deg turn at" in r]
    assert turns and all(r.startswith("z: the ") for r in turns)
    assert "deg bank; its legs allow" in turns[0]


def test_multirotors_stop_and_turn():
    sc = _scenario("multirotor")
    ms = build_missions(sc, {"z": ZIGZAG, "s": STRAIGHT_NORTH})
    ver = verify_tracks(sc, [m.track for m in ms.missions])
    assert not [r for r in ver.reasons if "turn" in r]


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "high-latitude"])
def test_the_bundled_cases_stay_feasible(name):
    from api.pipeline import run_pipeline
    from gcs_planner.scenario import load_scenario

    output = run_pipeline(load_scenario(ROOT / "scenarios" / f"{name}.json"), plot=False)
    assert output.result.verification.feasible, output.result.verification.reasons
