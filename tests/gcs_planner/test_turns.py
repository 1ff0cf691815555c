"""Turns: the minimum radius, what a corner needs, the turn term and the hard check."""

import math

import numpy as np
import pytest

from gcs_planner.costs.turn import FREE_RATIO, turn_cost
from gcs_planner.objective import FleetObjective
from gcs_planner.result import FlightTrack
from gcs_planner.turns import (
    MAX_TAN_HALF,
    arc_saving_m,
    corner_tangents,
    need_ratio,
    polyline_corners,
    turn_radius_m,
)
from gcs_planner.vehicles import FIXED_WING, MULTIROTOR
from gcs_planner.verification import turn_check, verify_tracks
from tests.gcs_planner.conftest import flat_scenario

UAV = {"id": "p", "start": [5, 5, 0], "target": [45, 5, 100], "speed_mps": [40, 50],
       "safe_height_m": 50}


def test_radius_from_speed_and_bank():
    # R = v^2 / (g tan(bank)): 50 m/s at 45 deg is 254.9 m; at 30 deg 441.5 m
    assert turn_radius_m(50.0, 45.0) == pytest.approx(2500 / 9.80665)
    assert turn_radius_m(50.0, 30.0) == pytest.approx(2500 / 9.80665 / math.tan(math.pi / 6))
    assert FIXED_WING.min_turn_radius_m(50.0) == pytest.approx(254.93, abs=0.01)
    assert MULTIROTOR.min_turn_radius_m(15.0) == 0.0  # it stops and turns


def test_corner_needs_half_the_shorter_leg():
    # a right angle between legs of 1 km and 3 km: tan(45 deg) = 1, half leg 500 m
    dx, dy = np.array([1000.0, 0.0]), np.array([0.0, 3000.0])
    tan_half, half = corner_tangents(dx, dy, np.hypot(dx, dy))
    assert tan_half[0] == pytest.approx(1.0)
    assert half[0] == pytest.approx(500.0)
    assert need_ratio(tan_half, half, 255.0)[0] == pytest.approx(0.51)
    assert arc_saving_m(tan_half, 100.0)[0] == pytest.approx(200.0 - 50.0 * math.pi)
    # straight on: no turn; a reversal: the tightest there is
    tan_half, _ = corner_tangents(np.array([1.0, 2.0]), np.array([0.0, 0.0]), np.array([1, 2.0]))
    assert tan_half[0] == 0.0
    tan_half, _ = corner_tangents(np.array([1.0, -2.0]), np.array([0.0, 0.0]), np.array([1, 2.0]))
    assert tan_half[0] == MAX_TAN_HALF


def test_holds_are_not_corners():
    pts = np.array([[0, 0, 0], [1, 0, 50], [1, 0, 50], [2, 1, 50]], dtype=float)
    vertex, tan_half, half = polyline_corners(pts)
    assert list(vertex) == [2] and tan_half[0] == pytest.approx(math.tan(math.pi / 8))
    assert half[0] == pytest.approx(500.0)


def test_turn_term_is_zero_for_flyable_corners_and_grows_beyond():
    def legs(path_km):
        d = np.diff(np.asarray(path_km, dtype=float)[:, :2], axis=0).T[:, None, None, :] * 1e3
        return d[0], d[1], np.hypot(d[0], d[1])

    gentle = [[0, 0], [10, 1], [20, 0]]
    zigzag = [[0, 0], [10, 0], [9, 0.5], [20, 0]]
    r = np.array([255.0])
    assert turn_cost(*legs(gentle), r)[0, 0] == 0.0
    assert turn_cost(*legs(zigzag), r)[0, 0] > 10.0
    # free up to FREE_RATIO of the room, linear beyond
    tan_half = math.tan(math.radians(45))
    edge = [[0, 0], [1, 0], [1, 1]]  # right angle, 500 m each side
    r_edge = np.array([FREE_RATIO * 500.0 / tan_half])
    assert turn_cost(*legs(edge), r_edge)[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert turn_cost(*legs(edge), 2 * r_edge)[0, 0] == pytest.approx(10.0 * FREE_RATIO)


def test_objective_adds_the_turn_term_with_the_angle_weight():
    sc = flat_scenario([UAV])
    obj = FleetObjective.from_scenario(sc, waypoints=3)
    assert obj.turn_radius_m[0] == pytest.approx(FIXED_WING.min_turn_radius_m(50.0))
    straight = [[5, 5, 0], [15, 5, 100], [25, 5, 100], [35, 5, 100], [45, 5, 100]]
    zigzag = [[5, 5, 0], [15, 5, 100], [14, 6, 100], [35, 5, 100], [45, 5, 100]]
    costs = obj.path_costs_of(np.array([[straight, zigzag]]))
    assert costs.turn[0, 0] == 0.0 and costs.turn[0, 1] > 0.0
    w = obj.weights
    base = w[0] * costs.fuel + w[1] * costs.angle + w[2] * costs.height + w[3] * costs.threat
    np.testing.assert_allclose(costs.base, base + w[1] * costs.turn)
    # a multirotor stops and turns: no turn term
    copter = flat_scenario([{**UAV, "speed_mps": [5, 15]}], mission={"vehicle_type": "multirotor"})
    obj = FleetObjective.from_scenario(copter, waypoints=3)
    assert obj.path_costs_of(np.array([[zigzag]])).turn[0, 0] == 0.0


def _track(points, speed_mps):
    pts = np.asarray(points, dtype=float)
    d = np.diff(pts, axis=0)
    d[:, :2] *= 1000.0
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(d, axis=1)) / speed_mps])
    return FlightTrack(uav_id="p", points_km=pts, times_s=t, cruise_start_index=1)


def test_verification_refuses_a_turn_tighter_than_the_bank_allows():
    sc = flat_scenario([UAV])
    # 150 deg turn between 1 km legs: R tan(75 deg) = 951 m at 50 m/s > 500 m of room
    sharp = [[5, 5, 0], [15, 5, 100], [16, 5, 100], [15.134, 5.5, 100], [45, 5, 100]]
    ver = verify_tracks(sc, [_track(sharp, 50.0)])
    assert not ver.feasible
    first, second = [r for r in ver.reasons if "turn" in r]
    assert "151 deg turn at [15.134 km, 5.500 km" in second
    reason = first
    assert reason.startswith("p: the 150 deg turn at [16.000 km, 5.000 km, 100.0 m]")
    assert "needs a radius of 255 m at 50.0 m/s and 45 deg bank; its legs allow 134 m" in reason
    assert ver.uavs[0].max_turn_need > 1.0
    # flown slowly enough (R = 134 m needs v <= 36 m/s) the same corner is flyable
    need, why = turn_check(_track(sharp, 30.0), 45.0)
    assert why == [] and need < 1.0
    # a multirotor stops and turns; a scenario may set its own bank limit
    assert turn_check(_track(sharp, 50.0), None) == (0.0, [])
    steep = flat_scenario([UAV], limits={"max_bank_deg": 80.0})
    assert not [r for r in verify_tracks(steep, [_track(sharp, 50.0)]).reasons if "turn" in r]
