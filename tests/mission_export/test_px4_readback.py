"""The read-back comparison with PX4's storage rules (measured on PX4 SITL,
docs/calibration.md "PX4 mission storage"): what PX4 drops passes with a warning, a real
difference (a moved waypoint, another altitude, a wrong speed) is still refused."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    MissionItemInt,
)
from mission_export.mavlink_link import VehicleIdentity
from mission_export.upload import (
    UploadOptions,
    compare_missions,
    mission_for_vehicle,
    storage_rules,
    takeoff_landing_problem,
    unstored_differences,
    upload_mission,
)
from tests.fakes.fake_vehicle import FakeVehicle, FakeVehicleConfig
from tests.fakes.sample_missions import sample_mission

INT_TWIN = {0: 5, 3: 6, 10: 11}  # PX4 reads the plain global frames back as *_INT
# what PX4 SITL read back as 0 (docs/calibration.md)
DROPPED = {CMD_NAV_TAKEOFF: (1, 2, 3), CMD_NAV_WAYPOINT: (3,)}


def f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def as_px4_reads_back(mission: list[MissionItemInt]) -> list[MissionItemInt]:
    """What PX4 SITL returned for a mission uploaded without its home item."""
    out = []
    for item in mission:
        params = list(item.params)
        for index in DROPPED.get(item.command, ()):
            params[index - 1] = 0.0
        # yaw is kept in radians as float32: 10 deg reads back as 9.999999046 deg
        params = [p if math.isnan(p) else f32(p) for p in params]
        if item.command in (CMD_NAV_WAYPOINT, CMD_NAV_TAKEOFF, CMD_NAV_LOITER_UNLIM) and \
                not math.isnan(params[3]):
            params[3] = f32(math.degrees(f32(math.radians(params[3]))))
        out.append(replace(item, frame=INT_TWIN.get(item.frame, item.frame), current=0,
                           param1=params[0], param2=params[1], param3=params[2],
                           param4=params[3], z=f32(item.z)))
    return out


def px4(mav_type: int) -> VehicleIdentity:
    return VehicleIdentity(system_id=1, component_id=1, autopilot=mavlink2.MAV_AUTOPILOT_PX4,
                           mav_type=mav_type, system_status=mavlink2.MAV_STATE_STANDBY)


PLANE = px4(mavlink2.MAV_TYPE_FIXED_WING)
QUAD = px4(mavlink2.MAV_TYPE_QUADROTOR)


def px4_mission() -> list[MissionItemInt]:
    items = sample_mission(8)
    items[4] = replace(items[4], param2=25.0, param3=10.0, param4=10.0)  # radius, pass-by, yaw
    items[5] = replace(items[5], param4=math.nan, z=60.123)
    items.append(MissionItemInt(seq=8, frame=FRAME_GLOBAL_RELATIVE_ALT,
                                command=CMD_NAV_LOITER_UNLIM, param3=80.0, param4=math.nan,
                                x=items[7].x, y=items[7].y, z=items[7].z))
    return mission_for_vehicle(items, send_home=False)


@pytest.mark.parametrize("vehicle", [PLANE, QUAD], ids=["fixed_wing", "quadrotor"])
def test_what_px4_drops_passes_and_is_reported(vehicle):
    sent = px4_mission()
    read = as_px4_reads_back(sent)
    rules = storage_rules(vehicle)
    assert compare_missions(sent, read, skip_home=False, unstored=rules.unstored) == []
    assert unstored_differences(sent, read, rules.unstored) == [
        "seq 0 NAV_TAKEOFF param1 15 -> 0", "seq 3 NAV_WAYPOINT param3 10 -> 0"]
    assert "FW_TKO_PITCH_MIN" in rules.instead


def test_ardupilot_rules_would_refuse_the_px4_read_back():
    # the rules follow the autopilot: PX4's dropped pitch is an ArduPlane difference
    sent = px4_mission()
    read = as_px4_reads_back(sent)
    plane = replace(PLANE, autopilot=mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA)
    differences = compare_missions(sent, read, skip_home=False,
                                   unstored=storage_rules(plane).unstored)
    assert differences == ["seq 0: param1 sent 15.0, read back 0.0",
                           "seq 3: param3 sent 10.0, read back 0.0"]


@pytest.mark.parametrize("change, expected", [
    (lambda r: replace(r[3], x=r[3].x + 1), "seq 3: x/y sent"),  # moved by ~1 cm
    (lambda r: replace(r[4], z=r[4].z + 0.5), "seq 4: z sent"),
    (lambda r: replace(r[0], z=r[0].z - 10.0), "seq 0: z sent"),  # takeoff altitude
    (lambda r: replace(r[0], x=r[0].x + 100), "seq 0: x/y sent"),  # takeoff position
    (lambda r: replace(r[1], param2=r[1].param2 - 1.0), "seq 1: param2 sent 15.0"),  # speed
    (lambda r: replace(r[1], param1=1.0), "seq 1: param1 sent 0.0"),  # ground speed type
    (lambda r: replace(r[3], param2=0.0), "seq 3: param2 sent 25.0"),  # acceptance radius
    (lambda r: replace(r[3], command=CMD_DO_CHANGE_SPEED), "seq 3: command sent 16"),
    (lambda r: replace(r[7], param3=0.0), "seq 7: param3 sent 80.0"),  # loiter radius
])
@pytest.mark.parametrize("vehicle", [PLANE, QUAD], ids=["fixed_wing", "quadrotor"])
def test_a_real_difference_is_still_refused(vehicle, change, expected):
    sent = px4_mission()
    read = as_px4_reads_back(sent)
    changed = change(read)
    read[changed.seq] = changed
    differences = compare_missions(sent, read, skip_home=False,
                                   unstored=storage_rules(vehicle).unstored)
    assert len(differences) == 1 and differences[0].startswith(expected), differences


def test_a_lost_item_is_refused():
    sent = px4_mission()
    read = as_px4_reads_back(sent)[:-1]
    assert compare_missions(sent, read, skip_home=False,
                            unstored=storage_rules(PLANE).unstored) == [
        "count: sent 8 items, read back 7"]


def test_other_autopilots_keep_everything():
    generic = replace(PLANE, autopilot=mavlink2.MAV_AUTOPILOT_GENERIC)
    assert storage_rules(generic).unstored == {}


# -- MIS_TKO_LAND_REQ ----------------------------------------------------------------
@pytest.mark.parametrize("requirement, has_takeoff, has_landing, problem", [
    (0, False, False, None), (0, True, False, None),
    (1, True, False, None), (1, False, True, "a takeoff is required"),
    (2, True, True, None), (2, True, False, "a landing is required"),
    (3, True, True, None), (3, False, True, "a takeoff is required"),
    (3, True, False, "a landing is required"),
    (4, False, False, None), (4, True, True, None), (4, True, False, "takeoff but no NAV_LAND"),
    (5, False, True, "landing but no NAV_TAKEOFF"),
])
def test_takeoff_landing_requirement(requirement, has_takeoff, has_landing, problem):
    mission = px4_mission()
    if not has_takeoff:
        mission[0] = replace(mission[0], command=CMD_NAV_WAYPOINT)
    if has_landing:
        mission[-1] = replace(mission[-1], command=mavlink2.MAV_CMD_NAV_LAND)
    found = takeoff_landing_problem(requirement, mission)
    assert (found is None) if problem is None else (problem in found)


def px4_plane(requirement: int | None) -> FakeVehicleConfig:
    params = {} if requirement is None else {
        "MIS_TKO_LAND_REQ": (float(requirement), mavlink2.MAV_PARAM_TYPE_INT32)}
    return FakeVehicleConfig(autopilot=mavlink2.MAV_AUTOPILOT_PX4, legacy_requests=False,
                             params=params)


FAST = UploadOptions(heartbeat_timeout_s=3.0, request_timeout_s=0.4, total_timeout_s=10.0,
                     param_timeout_s=0.2, param_retries=1, check_speed_limits=False)


def test_px4_requiring_a_landing_refuses_a_mission_without_one_before_sending_it():
    items = sample_mission(6)
    with FakeVehicle(px4_plane(2)) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST, vehicle="uav1")
        assert not result.accepted and result.error_code == "MIS_TKO_LAND_REQ"
        assert result.stage == "preflight"
        assert "MIS_TKO_LAND_REQ = 2 (a landing is required and the mission has no " \
               "NAV_LAND)" in result.error
        assert 'mission.end_action "land"' in result.error
        assert vehicle.counts_received == []  # nothing was sent


@pytest.mark.parametrize("requirement, landing", [(0, False), (2, True), (None, False)])
def test_px4_takeoff_landing_requirement_met_uploads(requirement, landing):
    items = sample_mission(6)
    if landing:
        last = items[-1]
        items.append(replace(last, seq=len(items), command=mavlink2.MAV_CMD_NAV_LAND, z=0.0))
    with FakeVehicle(px4_plane(requirement)) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST, vehicle="uav1")
        assert result.ok, result.error
        unchecked = [w for w in result.warnings if "MIS_TKO_LAND_REQ did not answer" in w]
        assert len(unchecked) == (1 if requirement is None else 0)
