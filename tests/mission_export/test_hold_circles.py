"""A fixed wing holds on a circle: its radius is one the vehicle can fly at its speed, the
exported NAV_LOITER_TIME / NAV_LOITER_UNLIM carry it, and the checker judges the circle
(terrain, bounds, other UAVs), not only its centre."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_planner.result import FlightTrack
from gcs_planner.scenario import parse_scenario
from gcs_planner.turns import HOLD_RADIUS_MARGIN, hold_radius_m, turn_radius_m
from gcs_planner.validity import PlanView, check_plan
from gcs_planner.validity import clearance as clearance_check
from gcs_planner.validity import holds as holds_check
from gcs_planner.validity import separation as separation_check
from gcs_planner.validity.holds import holds_of
from gcs_planner.vehicles import FIXED_WING
from mission_export import items as mi
from mission_export.missions.sync import draft_missions, finalise_missions, schedule_missions
from tests.mission_export.hand_paths import hand_paths
from tests.mission_export.test_missions import multirotor_scenario, scenario


def planes(speed_mps=(22.0, 26.0)):
    """Three planes, the third with a short leg: it must lose ~280 s (window_gap loiter)."""
    data = scenario("paper-case1").model_dump(mode="json")
    data["mission"] = {**data["mission"], "window_gap": "loiter"}
    data["bounds"] = {"x_km": [0, 12], "y_km": [0, 12], "z_m": [0, 500]}
    data["terrain"]["peaks"] = []
    data["limits"] = {**data["limits"], "min_clearance_m": 15.0}
    data["fleet"] = [
        {"id": "a", "start": [1, 1, 0], "target": [10, 2, 80], "speed_mps": list(speed_mps),
         "safe_height_m": 40},
        {"id": "b", "start": [1, 5, 0], "target": [9, 10, 80], "speed_mps": list(speed_mps),
         "safe_height_m": 40},
        {"id": "c", "start": [4, 6, 0], "target": [6.5, 6.5, 80], "speed_mps": list(speed_mps),
         "safe_height_m": 40},
    ]
    return parse_scenario(data)


def export(sc):
    draft = draft_missions(sc, hand_paths(sc, stations=3))
    schedule = schedule_missions(draft)
    return draft, schedule, finalise_missions(draft, schedule)


def test_the_hold_radius_is_one_the_vehicle_can_turn_on():
    # ArduPlane's 80 m at SITL speeds: its 45 deg turn at 24 m/s is 59 m (x 1.2 = 71 m);
    # at 26 m/s 69 m, x 1.2 = 83 m: wider than the default
    assert turn_radius_m(24.0, 45.0) == pytest.approx(58.7, abs=0.1)
    assert hold_radius_m(24.0, 45.0, 80.0) == 80.0
    assert hold_radius_m(26.0, 45.0, 80.0) == 83.0
    # the paper's 50 m/s planes cannot fly an 80 m circle: 1.2 x 255 m
    wide = hold_radius_m(50.0, 45.0, 80.0)
    assert wide == math.ceil(HOLD_RADIUS_MARGIN * 50.0**2 / (9.80665 * math.tan(math.pi / 4)))
    # downwind the circle needs the bank of airspeed + wind
    assert hold_radius_m(50.0, 45.0, 80.0, wind_mps=10.0) > wide
    # a multirotor holds on the spot
    assert hold_radius_m(10.0, None, 0.0) == 0.0


@pytest.mark.parametrize("speed_mps", [(22.0, 26.0), (40.0, 60.0)])
def test_the_exported_hold_and_end_loiter_carry_a_flyable_radius(speed_mps):
    sc = planes(speed_mps)
    _, schedule, ms = export(sc)
    c = schedule.uav("c")
    assert c.hold_s > 0.0
    tas = c.speed_mps * float(FIXED_WING.tas_ratio_at(sc.origin.alt_amsl_m + 60.0))
    assert c.hold_radius_m >= HOLD_RADIUS_MARGIN * float(turn_radius_m(tas, 45.0)) - 1.0
    assert c.hold_radius_m >= FIXED_WING.loiter_radius_m
    loiter = [i for i in ms.mission("c").items if i.command == mi.CMD_NAV_LOITER_TIME]
    assert len(loiter) == 1 and loiter[0].param3 == c.hold_radius_m
    for m in ms.missions:
        end = m.items[-1]
        assert end.command == mi.CMD_NAV_LOITER_UNLIM  # the scenario's end action
        v = schedule.uav(m.uav_id).speed_mps
        assert end.param3 >= HOLD_RADIUS_MARGIN * float(turn_radius_m(v, 45.0))
    # no other UAV holds: radius 0 in the schedule
    assert schedule.uav("a").hold_radius_m == 0.0 == schedule.uav("b").hold_radius_m


def test_a_uav_passing_the_circle_is_refused_where_the_centre_alone_would_pass():
    sc = planes()
    draft, schedule, ms = export(sc)
    tracks = {m.uav_id: m.track for m in ms.missions}
    (centre, t0, t1), = holds_of(tracks["c"])
    r = schedule.uav("c").hold_radius_m
    # a crosses 150 m north of c's hold point, at its altitude, while c holds: the
    # centre is 150 m away (above the 100 m minimum), the circle only 150 - r
    y = centre[1] + 0.150
    passing = FlightTrack(uav_id="a", points_km=np.array([[centre[0] - 3.0, y, centre[2]],
                                                          [centre[0] + 3.0, y, centre[2]]]),
                          times_s=np.array([t0, t1]), cruise_start_index=0)
    view = PlanView(sc, [passing, tracks["b"], tracks["c"]], schedule=schedule,
                    profile=draft.profile, profiles=draft.profiles)
    assert not [x for x in separation_check.check(view).reasons if "c" in x.split(":")[0]]
    reasons = holds_check.check(view).reasons
    assert len(reasons) == 1
    assert reasons[0].startswith("c and a: a comes within ")
    assert f"{150 - r:.0f} m of c's hold circle ({r:.0f} m radius)" in reasons[0]
    # through check_plan too: the plan is not feasible
    verdict = check_plan(sc, [passing, tracks["b"], tracks["c"]], schedule=schedule,
                         profile=draft.profile, profiles=draft.profiles)
    assert not verdict.feasible and reasons[0] in verdict.reasons


def test_a_circle_over_a_hill_beside_the_hold_point_is_refused():
    sc = planes()
    draft, schedule, ms = export(sc)
    tracks = [m.track for m in ms.missions]
    (centre, _, _), = holds_of(ms.mission("c").track)
    r = schedule.uav("c").hold_radius_m
    # a narrow hill on the circle, south of the hold point (away from the climb, which
    # comes from the west-south-west), as high as the hold
    data = sc.model_dump(mode="json")
    data["terrain"]["peaks"] = [{"height_m": float(centre[2]),
                                 "center_km": [float(centre[0]),
                                               float(centre[1] - r / 1000.0)],
                                 "slope_km": [0.05, 0.05]}]
    hilly = parse_scenario(data)
    view = PlanView(hilly, tracks, schedule=schedule, profile=draft.profile,
                    profiles=draft.profiles)
    point = [x for x in clearance_check.check(view).reasons if x.startswith("c:")]
    assert not point  # the hold point itself clears the hill
    circle = [x for x in holds_check.check(view).reasons if "hold circle" in x]
    assert len(circle) == 1 and circle[0].startswith("c: the hold circle (")
    assert "above the terrain" in circle[0]


def test_a_circle_leaving_the_bounds_is_refused():
    sc = planes()
    draft, schedule, ms = export(sc)
    (centre, _, _), = holds_of(ms.mission("c").track)
    # bounds that end 20 m west of the hold point (model_copy: no re-validation)
    narrow = sc.model_copy(update={"bounds": sc.bounds.model_copy(
        update={"x_km": (float(centre[0]) - 0.02, 12.0)})})
    view = PlanView(narrow, [m.track for m in ms.missions], schedule=schedule)
    reasons = holds_check.check(view).reasons
    assert any(x.startswith("c: the hold circle") and "leaves the bounds" in x
               for x in reasons)


def test_a_multirotor_holds_on_the_spot():
    sc = multirotor_scenario()
    draft, schedule, ms = export(sc)
    assert schedule.uav("c").hold_s > 0.0 and schedule.uav("c").hold_radius_m == 0.0
    loiter = [i for i in ms.mission("c").items if i.command == mi.CMD_NAV_LOITER_TIME]
    assert loiter[0].param3 == 0.0
    view = PlanView(sc, [m.track for m in ms.missions], schedule=schedule)
    assert holds_check.check(view).reasons == []
