"""The repair pass after the optimizer: clearance between waypoints, climb limits, turns."""

import math

import numpy as np
import pytest

from gcs_planner.planner import tracks_at_speed
from gcs_planner.repair import LIFT_MARGIN_M, TURN_TARGET, _needs, repair_path, repair_paths
from gcs_planner.terrain import TerrainModel
from gcs_planner.verification import verify_tracks
from tests.gcs_planner.conftest import flat_scenario

PEAK = {"height_m": 200, "center_km": [25, 5], "slope_km": [3, 3]}
UAV = {"id": "p", "start": [5, 5, 0], "target": [45, 5, 100], "speed_mps": [40, 50],
       "safe_height_m": 50}


def _verify(sc, path, speed=45.0):
    return verify_tracks(sc, tracks_at_speed(["p"], np.array([path]), np.array([speed])))


def test_a_segment_grazing_a_peak_between_waypoints_is_lifted_just_enough():
    sc = flat_scenario([UAV], peaks=[PEAK])
    terrain = TerrainModel.from_terrain(sc.terrain)
    # waypoints either side of the peak at 140 m: the segment passes over the top
    # (200 m) at 140 m + ... below the minimum clearance
    path = np.array([[5, 5, 0], [15, 5, 140], [22, 5, 200], [28, 5, 200], [35, 5, 140],
                     [45, 5, 100]], dtype=float)
    before = _verify(sc, path)
    assert not before.feasible and "clearance" in before.reasons[0]
    fixed, notes = repair_path(sc, terrain, path, 0.0)
    assert notes and notes[0].startswith("lifted")
    after = _verify(sc, fixed)
    assert after.feasible, after.reasons
    assert after.uavs[0].min_clearance_m == pytest.approx(30.0 + LIFT_MARGIN_M, abs=0.5)
    # only lifts, start and target fixed, x and y unchanged
    assert np.all(fixed[:, 2] >= path[:, 2]) and np.all(fixed[:, :2] == path[:, :2])
    assert np.all(fixed[[0, -1]] == path[[0, -1]])
    again, _ = repair_path(sc, terrain, path, 0.0)
    assert np.array_equal(again, fixed)  # deterministic


def test_lifts_are_propagated_within_the_climb_limits():
    sc = flat_scenario([UAV], peaks=[PEAK])
    terrain = TerrainModel.from_terrain(sc.terrain)
    # a dive right after the peak: lifting P3 would make P3 -> P4 too steep
    path = np.array([[5, 5, 0], [15, 5, 150], [25, 5, 215], [27, 5, 60], [35, 5, 60],
                     [45, 5, 100]], dtype=float)
    fixed, _ = repair_path(sc, terrain, path, 0.0)
    ver = _verify(sc, fixed)
    assert ver.feasible, ver.reasons
    assert ver.uavs[0].max_dive_deg <= sc.limits.max_dive_deg


def test_a_tight_corner_is_smoothed():
    sc = flat_scenario([UAV])
    terrain = TerrainModel.from_terrain(sc.terrain)
    # P2 300 m aside of P1: 80 deg turns at both on legs of 300 m (room for ~180 m)
    path = np.array([[5, 5, 0], [15, 5, 100], [15.05, 5.3, 100], [25, 5, 100], [45, 5, 100]],
                    dtype=float)
    radius = 50.0 ** 2 / (9.80665 * math.tan(math.radians(45)))
    assert _needs(path, radius).max() > 1.0
    fixed, notes = repair_path(sc, terrain, path, radius)
    assert notes[0].startswith("smoothed the turns at waypoints P")
    assert _needs(fixed, radius).max() <= TURN_TARGET + 1e-9
    assert _verify(sc, fixed, 50.0).feasible


def test_a_flyable_plan_is_left_alone():
    sc = flat_scenario([UAV])
    path = np.array([[[5, 5, 0], [15, 5, 100], [25, 5.5, 100], [35, 5, 100], [45, 5, 100]]],
                    dtype=float)
    fixed, notes = repair_paths(sc, path, np.array([50.0]))
    assert notes == [] and np.array_equal(fixed, path)


def test_a_uav_that_may_not_hold_gets_a_smooth_detour_instead():
    from gcs_planner.repair import _length_m, lengthen_path, longest_detour_m

    sc = flat_scenario([UAV], peaks=[PEAK])
    terrain = TerrainModel.from_terrain(sc.terrain)
    path = np.array([[5, 5, 0], [15, 8, 100], [25, 9, 120], [35, 8, 100], [45, 5, 100]],
                    dtype=float)
    want = 1.1 * _length_m(path)
    longer, notes = lengthen_path(sc, terrain, path, want, 255.0)
    assert notes[0].startswith("lengthened by 4.") and "bulge to the left" in notes[0]
    assert want <= _length_m(longer) < 1.01 * want
    assert _verify(sc, longer, 50.0).feasible
    assert np.array_equal(lengthen_path(sc, terrain, path, want, 255.0)[0], longer)
    # beyond the widest detour: left as it is (the scenario is refused when read)
    reach = longest_detour_m(path[0], path[-1], 3)
    assert lengthen_path(sc, terrain, path, 1.2 * reach, 255.0) == (path, [])
