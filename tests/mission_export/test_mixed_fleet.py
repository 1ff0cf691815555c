"""Fleets mixing autopilots: each UAV's `vehicle` picks its profile, every UAV is timed
by its own on the one schedule, and its files follow its autopilot's conventions."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs_planner.scenario import ScenarioError, VehicleName, parse_scenario
from gcs_planner.timing import flight_times
from gcs_planner.validity import check_plan
from gcs_planner.vehicles import (
    FIXED_WING,
    MULTIROTOR,
    PX4_FIXED_WING,
    PX4_MULTIROTOR,
    VEHICLES,
)
from mission_export.files import write_mission_files
from mission_export.missions import build_missions
from mission_export.missions.sync import draft_missions, finalise_missions, schedule_missions
from mission_export.qgc_plan import FIRMWARE_TYPES
from tests.mission_export.hand_paths import hand_paths
from tests.mission_export.test_missions import multirotor_scenario, scenario

ROOT = Path(__file__).resolve().parents[2]


def with_vehicles(sc, vehicles, speed_mps=None):
    data = sc.model_dump(mode="json")
    for uav, vehicle in zip(data["fleet"], vehicles, strict=True):
        uav["vehicle"] = vehicle
        if speed_mps is not None:
            uav["speed_mps"] = speed_mps
    return parse_scenario(data)


def test_every_named_vehicle_has_a_profile():
    import typing

    assert set(typing.get_args(VehicleName)) == set(VEHICLES)
    assert VEHICLES["px4-quad"] is PX4_MULTIROTOR and VEHICLES["arducopter"] is MULTIROTOR
    assert {p.autopilot for p in VEHICLES.values()} == {"ardupilot", "px4"}


def test_a_mixed_multirotor_fleet_arrives_together_each_by_its_own_profile(tmp_path):
    sc = with_vehicles(multirotor_scenario(), ["px4-quad", "arducopter", None], [5.0, 11.0])
    ms = build_missions(sc, hand_paths(sc, stations=3))
    t_star = ms.arrival_time_s
    by_id = {m.uav_id: m for m in ms.missions}
    assert [by_id[u].autopilot for u in ("a", "b", "c")] == ["px4", "ardupilot", "ardupilot"]
    assert ms.arrival_spread_s < 1e-6
    for m in ms.missions:
        assert m.arrival_s == pytest.approx(t_star, abs=1e-6)
    # uav a is timed by PX4's profile: ArduCopter's would put it elsewhere
    a = by_id["a"]
    common = dict(cruise_start_index=a.track.cruise_start_index, takeoff_alt_m=a.takeoff_alt_m,
                  speed_mps=a.speed_mps, origin_alt_amsl_m=sc.origin.alt_amsl_m,
                  acceptance_radius_m=a.acceptance_radius_m)
    own = flight_times(a.track.points_km, profile=PX4_MULTIROTOR, **common).arrival_s
    other = flight_times(a.track.points_km, profile=MULTIROTOR, **common).arrival_s
    assert own == pytest.approx(t_star, abs=1e-6)
    assert abs(other - t_star) > 2.0  # PX4 takes ~24 s to 20 m, ArduCopter 8 s
    write_mission_files(tmp_path, ms)
    firmware = {u: json.loads((tmp_path / f"{u}.plan").read_text())["mission"]["firmwareType"]
                for u in ("a", "b", "c")}
    assert firmware == {"a": FIRMWARE_TYPES["px4"], "b": FIRMWARE_TYPES["ardupilot"],
                        "c": FIRMWARE_TYPES["ardupilot"]}


def test_a_mixed_plane_fleet_writes_each_autopilots_takeoff():
    # the paper's 40-60 m/s are beyond PX4's FW_AIRSPD_MAX: refused when read, for the
    # PX4 plane only (each UAV against its own vehicle's limits)
    with pytest.raises(ScenarioError, match=r"^fleet.0.speed_mps \(uav1\) \[40, 60\] m/s: a "
                                            r"fixed_wing is commanded \[10, 20\] m/s airspeed"):
        with_vehicles(scenario("paper-case1"), ["px4-plane", "arduplane", None])
    data = scenario("paper-case1").model_dump(mode="json")
    for uav, vehicle in zip(data["fleet"], ["px4-plane", "arduplane", None], strict=True):
        uav["vehicle"] = vehicle
    for uav in data["fleet"]:
        uav["speed_mps"] = [12.0, 19.0]
    data["fleet"][1]["vehicle"] = "arduplane"
    slow = parse_scenario(data)
    ms = build_missions(slow, hand_paths(slow, stations=3))
    px4, ardu = ms.mission("uav1"), ms.mission("uav2")
    assert px4.items[1].command == 22 and px4.items[1].param1 == 0.0  # FW_TKO_PITCH_MIN
    assert ardu.items[1].param1 == FIXED_WING.takeoff_pitch_deg
    assert px4.acceptance_radius_m == PX4_FIXED_WING.acceptance_radius_m
    assert ms.arrival_spread_s < 1e-6


@pytest.mark.parametrize("vehicle, mission, match", [
    ("px4", {}, r"fleet.0.vehicle: Input should be 'arduplane', 'arducopter', 'px4-plane'"),
    ("px4-quad", {}, r"fleet.0.vehicle \(uav1\): 'px4-quad' is a multirotor vehicle but "
                     r"mission.vehicle_type is 'fixed_wing'"),
    ("px4-plane", {"altitude_frame": "terrain"},
     r"fleet.0.vehicle \(uav1\): PX4 refuses the terrain altitude frame"),
    (3, {}, r"fleet.0.vehicle: Input should be"),
])
def test_a_wrong_vehicle_is_refused_naming_the_field(vehicle, mission, match):
    data = scenario("paper-case1").model_dump(mode="json")
    data["fleet"][0]["vehicle"] = vehicle
    data["mission"] = {**data["mission"], **mission}
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(data)


def test_the_checker_holds_each_uav_to_its_own_vehicle():
    """check_plan with per-UAV profiles: a speed an ArduPlane may fly is refused for
    the UAV named a PX4 plane (FW_AIRSPD_MAX 20 m/s), and only for it."""
    data = scenario("paper-case1").model_dump(mode="json")
    for uav in data["fleet"]:
        uav["speed_mps"] = [22.0, 26.0]  # the ArduPlane SITL's cruise range
    sc = parse_scenario(data)
    draft = draft_missions(sc, hand_paths(sc, stations=3))
    schedule = schedule_missions(draft)
    tracks = [m.track for m in finalise_missions(draft, schedule).missions]
    as_planned = check_plan(sc, tracks, schedule=schedule, profile=draft.profile,
                            profiles=draft.profiles)
    assert as_planned.feasible, as_planned.reasons
    mixed = check_plan(sc, tracks, schedule=schedule, profile=draft.profile,
                       profiles={**draft.profiles, "uav2": PX4_FIXED_WING})
    speed = [r for r in mixed.reasons if "commanded speed" in r]
    assert len(speed) == 1 and speed[0].startswith("uav2: ")
    assert "px4 fixed_wing limits [10, 20] m/s" in speed[0]


def test_the_pipeline_checks_a_mixed_fleet_by_each_uavs_profile(monkeypatch):
    import api.pipeline

    seen = {}
    real = api.pipeline.check_plan

    def spy(*args, **kwargs):
        seen.update(kwargs.get("profiles") or {})
        return real(*args, **kwargs)

    monkeypatch.setattr(api.pipeline, "check_plan", spy)
    sc = with_vehicles(multirotor_scenario(), ["px4-quad", "arducopter", None], [5.0, 11.0])
    out = api.pipeline.run_pipeline(sc, plot=False)
    assert seen == {"a": PX4_MULTIROTOR, "b": MULTIROTOR, "c": MULTIROTOR}
    assert out.result.verification.feasible, out.result.verification.reasons
