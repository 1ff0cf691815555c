"""The upload's pure parts: options, mission preparation, read-back comparison,
error codes, connection strings, speed-limit rules."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import MissionItemInt
from mission_export.mavlink_link import LinkError, VehicleIdentity, parse_connection
from mission_export.upload import (
    ARDUCOPTER_RULE,
    ARDUPLANE_RULE,
    PX4_FIXED_WING_RULE,
    InvalidMissionError,
    MissionAckError,
    UploadOptions,
    compare_missions,
    mission_for_vehicle,
    sends_home_item,
    speed_commands,
    speed_limit_rule,
    unstored_differences,
    unstored_params,
    upload_mission,
    validate_mission,
)
from tests.fakes.sample_missions import sample_mission


def identity(autopilot: int, mav_type: int = 1) -> VehicleIdentity:
    return VehicleIdentity(system_id=1, component_id=1, autopilot=autopilot,
                           mav_type=mav_type, system_status=mavlink2.MAV_STATE_STANDBY)


# -- options -------------------------------------------------------------------
@pytest.mark.parametrize("field, value", [
    ("item_timeout_s", 0), ("total_timeout_s", -1.0), ("request_timeout_s", math.nan),
    ("retries", -1), ("source_system", 0), ("home_item", "sometimes"),
    ("stall_timeout_s", math.inf),
])
def test_bad_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"UploadOptions.{field}"):
        UploadOptions(**{field: value})


def test_default_timeouts_are_the_mission_protocols():
    options = UploadOptions()
    assert (options.request_timeout_s, options.item_timeout_s, options.retries) == (1.5, 0.25, 5)
    assert (options.source_system, options.source_component) == (255, 190)
    assert options.stall_timeout_s == 10.0 < options.total_timeout_s


# -- preparation -----------------------------------------------------------------
def test_home_item_policy_by_autopilot():
    assert sends_home_item(identity(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA))
    assert not sends_home_item(identity(mavlink2.MAV_AUTOPILOT_PX4))
    assert not sends_home_item(identity(mavlink2.MAV_AUTOPILOT_GENERIC))
    assert sends_home_item(identity(mavlink2.MAV_AUTOPILOT_PX4), "send")
    assert not sends_home_item(identity(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA), "drop")


def test_dropping_home_renumbers_from_zero():
    items = sample_mission(6)
    mission = mission_for_vehicle(items, send_home=False)
    assert [m.seq for m in mission] == [0, 1, 2, 3, 4]
    assert [m.command for m in mission] == [m.command for m in items[1:]]
    assert mission_for_vehicle(items, send_home=True) == items


def test_invalid_missions_are_refused_naming_the_item():
    with pytest.raises(InvalidMissionError, match="no items"):
        validate_mission([], "uav1")
    items = sample_mission(6)
    items[3] = replace(items[3], seq=7)
    with pytest.raises(InvalidMissionError, match="item 3 has seq 7") as caught:
        validate_mission(items, "uav1")
    assert caught.value.vehicle == "uav1" and caught.value.code == "INVALID_MISSION"


def test_upload_of_an_invalid_mission_returns_an_error_result_without_raising():
    result = upload_mission("bogus-device", sample_mission(5), vehicle="uav1")
    assert not result.accepted and result.error_code == "CONNECTION_FAILED"
    assert result.stage == "connect" and "uav1" in result.error


def test_speed_commands_skip_no_change():
    items = sample_mission(6, speed_mps=30.0)
    items.append(replace(items[2], seq=6, param2=-1.0))
    assert speed_commands(items) == [(2, 0, 30.0)]


# -- read-back comparison -----------------------------------------------------------
def as_ardupilot_reads_back(items: list[MissionItemInt]) -> list[MissionItemInt]:
    """What ArduPilot returns for `items` (docs/calibration.md)."""
    twin = {5: 0, 6: 3, 11: 10}
    out = [MissionItemInt(seq=0, frame=0, command=16, x=-353632610, y=1491652299, z=584.09)]
    for item in items[1:]:
        if item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            out.append(replace(item, frame=0, x=0, y=0, z=0.0, current=0))
        else:
            out.append(replace(item, frame=twin.get(item.frame, item.frame), current=0,
                               z=round(item.z * 100) / 100))
    return out


def test_ardupilot_normalisation_is_not_a_difference():
    items = sample_mission(8, waypoint_frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    items[5] = replace(items[5], z=61.004)
    assert compare_missions(items, as_ardupilot_reads_back(items), skip_home=True) == []


def test_nan_param_sent_matches_the_autopilots_default():
    items = sample_mission(6)
    items[4] = replace(items[4], param4=math.nan)  # yaw: "not set", as the exporter writes
    read = as_ardupilot_reads_back(items)
    read[4] = replace(read[4], param4=0.0)
    assert compare_missions(items, read, skip_home=True) == []
    read[3] = replace(read[3], param4=math.nan)  # a value sent as 0 must not read back NaN
    assert compare_missions(items, read, skip_home=True) == [
        "seq 3: param4 sent 0.0, read back nan"]


def test_real_differences_are_reported():
    items = sample_mission(8)
    read = as_ardupilot_reads_back(items)
    read[4] = replace(read[4], z=read[4].z + 1.0)
    read[5] = replace(read[5], command=mavlink2.MAV_CMD_NAV_LOITER_UNLIM)
    read[2] = replace(read[2], param2=20.0)
    differences = compare_missions(items, read, skip_home=True)
    assert any(d.startswith("seq 4: z sent") for d in differences)
    assert any(d.startswith("seq 5: command sent 16, read back 17") for d in differences)
    assert any(d.startswith("seq 2: param2 sent 15.0, read back 20.0") for d in differences)
    assert compare_missions(items, read[:-1], skip_home=True)[0] == \
        "count: sent 8 items, read back 7"


def test_home_is_compared_when_not_skipped():
    items = sample_mission(5)
    read = as_ardupilot_reads_back(items)
    assert compare_missions(items, read, skip_home=False)
    assert not compare_missions(items, read, skip_home=True)


# -- errors ---------------------------------------------------------------------------
@pytest.mark.parametrize("result", sorted(mavlink2.enums["MAV_MISSION_RESULT"]))
def test_every_ack_code_becomes_a_named_error(result):
    if result == mavlink2.MAV_MISSION_RESULT_ENUM_END:
        return
    error = MissionAckError("uav2", "upload", result, "detail", seq=3)
    name = mavlink2.enums["MAV_MISSION_RESULT"][result].name
    assert error.code == name and error.result == result
    assert str(error) == f"uav2: upload: {name}: detail"


# -- connections -------------------------------------------------------------------------
def test_connection_strings():
    assert parse_connection("udpin:127.0.0.1:14550") == ("udpin:127.0.0.1:14550", 57600)
    assert parse_connection("tcp:localhost:5760")[0] == "tcp:localhost:5760"
    assert parse_connection("/dev/ttyACM0,115200") == ("/dev/ttyACM0", 115200)
    for bad in ("udpin:127.0.0.1", "udpout::14550", "flight.tlog", "udp:host:99999",
                "/dev/ttyACM0,fast"):
        with pytest.raises(LinkError):
            parse_connection(bad)


# -- speed rules ----------------------------------------------------------------------------
def test_speed_limit_rules_by_autopilot_and_airframe():
    ardupilot, px4 = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink2.MAV_AUTOPILOT_PX4
    assert speed_limit_rule(identity(ardupilot, mavlink2.MAV_TYPE_FIXED_WING)) is ARDUPLANE_RULE
    assert speed_limit_rule(identity(ardupilot, mavlink2.MAV_TYPE_QUADROTOR)) is ARDUCOPTER_RULE
    assert speed_limit_rule(identity(px4, mavlink2.MAV_TYPE_FIXED_WING)) is PX4_FIXED_WING_RULE
    assert speed_limit_rule(identity(mavlink2.MAV_AUTOPILOT_GENERIC)) is None
    assert speed_limit_rule(identity(ardupilot, mavlink2.MAV_TYPE_GROUND_ROVER)) is None


def test_heartbeats_of_ground_stations_and_cameras_are_not_the_vehicle():
    from pymavlink import mavutil

    from mission_export.mavlink_link import MavlinkLink

    peer = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1)
    peer.mav = mavlink2.MAVLink(peer, srcSystem=1, srcComponent=1)
    peer.first_byte = False
    port = peer.port.getsockname()[1]
    try:
        with MavlinkLink(f"udpout:127.0.0.1:{port}") as link:
            assert peer.recv_match(type="HEARTBEAT", blocking=True, timeout=3) is not None
            camera = mavlink2.MAVLink(peer, srcSystem=1, srcComponent=100)
            gcs = mavlink2.MAVLink(peer, srcSystem=255, srcComponent=190)
            camera.heartbeat_send(mavlink2.MAV_TYPE_CAMERA, mavlink2.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
            gcs.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 4)
            peer.mav.heartbeat_send(mavlink2.MAV_TYPE_FIXED_WING,
                                    mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3)
            found = link.wait_heartbeat(3.0)
            assert found is not None
            assert (found.system_id, found.component_id) == (1, 1)
            assert found.autopilot_name == "ardupilotmega" and found.type_name == "fixed_wing"
    finally:
        peer.close()


def test_arducopter_does_not_keep_the_waypoint_radius():
    # AP_Mission keeps NAV_WAYPOINT param2/param3 only in ArduPlane: ArduCopter SITL reads
    # an acceptance radius of 2 m back as 0 (it flies WP_RADIUS_M instead).
    items = sample_mission(6)
    items[4] = replace(items[4], param2=2.0)
    read = as_ardupilot_reads_back(items)
    read[4] = replace(read[4], param2=0.0)
    copter = identity(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink2.MAV_TYPE_QUADROTOR)
    plane = identity(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink2.MAV_TYPE_FIXED_WING)
    px4 = identity(mavlink2.MAV_AUTOPILOT_PX4, mavlink2.MAV_TYPE_QUADROTOR)
    assert compare_missions(items, read, skip_home=True, unstored=unstored_params(copter)) == []
    assert unstored_differences(items, read, unstored_params(copter)) == [
        "seq 4 NAV_WAYPOINT param2 2 -> 0"]
    for other in (plane, px4):  # they keep it: a lost radius is a difference
        assert compare_missions(items, read, skip_home=True, unstored=unstored_params(other)) \
            == ["seq 4: param2 sent 2.0, read back 0.0"]
    read[3] = replace(read[3], param1=5.0)  # other params of the command are still compared
    assert compare_missions(items, read, skip_home=True, unstored=unstored_params(copter)) == [
        "seq 3: param1 sent 0.0, read back 5.0"]
