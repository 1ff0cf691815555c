"""Fault injection: uploads to FakeVehicle peers answering the way ArduPilot SITL
does in the recorded transcripts, with faults switched on. Every fault ends in
time-bounded retries and then a clear error within its timeout, never a hang, and the other
vehicles still succeed."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.upload import (
    MissionAckError,
    UploadOptions,
    VehicleSession,
    upload_mission,
    upload_missions,
)
from tests.fakes.fake_vehicle import PX4, QUADROTOR, FakeVehicle, FakeVehicleConfig
from tests.fakes.sample_missions import sample_mission
from tests.mission_export.mavsdk_vehicle import MavsdkVehicle

pytestmark = pytest.mark.timeout(60)

INT16 = mavlink2.MAV_PARAM_TYPE_INT16
REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
FAST = UploadOptions(heartbeat_timeout_s=3.0, request_timeout_s=0.4, total_timeout_s=10.0,
                     param_timeout_s=0.2, param_retries=1)


def plane(**changes) -> FakeVehicleConfig:
    """An ArduPlane as docs/calibration.md shows it, with stock AIRSPEED limits unless changed."""
    config = FakeVehicleConfig(params={"AIRSPEED_MIN": (9.0, INT16),
                                       "AIRSPEED_MAX": (22.0, INT16)})
    return replace(config, **changes)


def test_ardupilot_legacy_requests_home_and_read_back_normalisation():
    # item 0 is home and sent; frame 6 waypoints come back as 3, the speed
    # command's frame 2 as 0, home as the autopilot's own: all still verified
    items = sample_mission(8, waypoint_frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    with FakeVehicle(plane()) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST, vehicle="uav1")
        assert result.ok, result.error
        assert result.verified and result.autopilot == "ardupilotmega"
        assert result.vehicle_type == "fixed_wing"
        assert result.items == 8
        assert vehicle.requests_sent == list(range(8))  # legacy MISSION_REQUEST, answered
        assert vehicle.mission[3]["frame"] == mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT
        assert vehicle.mission[2]["frame"] == 0


def test_ground_station_heartbeats_at_1hz_from_the_start_and_stop_on_close():
    with FakeVehicle(plane()) as vehicle:
        session = VehicleSession.open(vehicle.connection, options=FAST)
        time.sleep(1.3)
        thread = session.link._heartbeat_thread
        session.close()
        beats = list(vehicle.gcs_heartbeats)
        assert len(beats) >= 2
        gaps = [b - a for a, b in zip(beats, beats[1:], strict=False)]
        assert all(0.7 < gap < 1.6 for gap in gaps), gaps
        assert not thread.is_alive()
        time.sleep(1.2)
        assert len(vehicle.gcs_heartbeats) == len(beats)  # stopped


def test_dropped_request_is_recovered_by_retries():
    items = sample_mission(8)
    # re-requests after 0.5 s (ArduPilot: ~1 s) to keep a margin on a loaded machine
    config = plane(drop_first_request_for=frozenset({3}), rerequest_interval_s=0.5)
    with FakeVehicle(config) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        # item 2 was re-sent while the request for 3 was lost; the vehicle
        # answered those strays with INVALID_SEQUENCE and re-requested 3
        assert vehicle.items_received.count(2) >= 2
        assert mavlink2.MAV_MISSION_INVALID_SEQUENCE in vehicle.acks_sent
        assert vehicle.accepted_missions == 1


def test_nan_altitude_is_refused_with_invalid_param7_naming_vehicle_stage_and_item():
    items = sample_mission(8)
    items[4] = replace(items[4], z=math.nan)
    with FakeVehicle(plane()) as vehicle:
        started = time.monotonic()
        result = upload_mission(vehicle.connection, items, options=FAST, vehicle="uav3")
        assert time.monotonic() - started < 3.0
        assert not result.accepted and not result.ok
        assert result.error_code == "MAV_MISSION_INVALID_PARAM7"
        assert result.stage == "upload"
        assert result.error.startswith("uav3: upload: MAV_MISSION_INVALID_PARAM7")
        assert "item 4" in result.error
        assert any("not atomic" in w or "mix of old and new" in w for w in result.warnings)
        assert len(vehicle.mission) == 4  # what ArduPilot keeps of a rejected upload


def test_ack_error_carries_the_mav_mission_result():
    items = sample_mission(6)
    items[3] = replace(items[3], frame=mavlink2.MAV_FRAME_LOCAL_NED)
    with FakeVehicle(plane()) as vehicle, VehicleSession.open(vehicle.connection,
                                                              options=FAST) as session:
        with pytest.raises(MissionAckError) as caught:
            session.send_mission(session.prepare(items))
        error = caught.value
        assert error.result == mavlink2.MAV_MISSION_UNSUPPORTED_FRAME
        assert error.code == "MAV_MISSION_UNSUPPORTED_FRAME"
        assert error.seq == 3 and error.stage == "upload"


def test_no_space_while_booting_waits_for_standby_then_uploads():
    items = sample_mission(6)
    with FakeVehicle(plane(boot_s=1.2, heartbeat_interval_s=0.3)) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        assert any("booting" in w for w in result.warnings)
        assert all(count > 0 for count in vehicle.counts_received)


def test_no_space_refusal_with_a_stale_heartbeat_is_retried_with_backoff():
    # The heartbeat already says STANDBY but the vehicle still refuses (ArduPilot's
    # 1 Hz heartbeat lags its boot): NO_SPACE + "Only 0 items are supported"
    items = sample_mission(6)
    config = plane(boot_s=1.0, boot_status_in_heartbeat=False)
    with FakeVehicle(config) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        assert vehicle.acks_sent.count(mavlink2.MAV_MISSION_NO_SPACE) >= 1
        assert len(vehicle.counts_received) >= 2
        assert any("NO_SPACE" in w for w in result.warnings)


def test_mission_over_capacity_is_refused_at_once_with_the_capacity():
    items = sample_mission(30)
    with FakeVehicle(plane(capacity=20)) as vehicle:
        started = time.monotonic()
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert time.monotonic() - started < 3.0
        assert result.error_code == "MAV_MISSION_NO_SPACE"
        assert "at most 20 items" in result.error and "30" in result.error
        assert vehicle.counts_received == [30]  # no boot retries for a real refusal


def test_vehicle_that_never_answers_times_out_after_the_stall_timeout():
    items = sample_mission(6)
    options = replace(FAST, request_timeout_s=0.2, stall_timeout_s=0.9)
    with FakeVehicle(plane(ignore_missions=True)) as vehicle:
        started = time.monotonic()
        result = upload_mission(vehicle.connection, items, options=options, vehicle="uav9")
        elapsed = time.monotonic() - started
        assert result.error_code == "TIMEOUT" and result.stage == "upload"
        assert "no MISSION_REQUEST in 0.9 s (5 MISSION_COUNT sent)" in result.error
        assert vehicle.counts_received == [6] * 5  # every request_timeout_s, not counted
        assert elapsed < 3.0


def test_total_timeout_bounds_a_vehicle_whatever_the_retries():
    options = replace(FAST, request_timeout_s=0.3, retries=1000, total_timeout_s=1.0)
    with FakeVehicle(plane(ignore_missions=True)) as vehicle:
        started = time.monotonic()
        result = upload_mission(vehicle.connection, sample_mission(6), options=options)
        assert time.monotonic() - started < 2.0
        assert result.error_code == "TIMEOUT" and "total timeout of 1.0 s" in result.error
        assert 2 <= len(vehicle.counts_received) <= 5


def test_vehicle_going_quiet_mid_upload_is_recovered_by_a_restart():
    # The request for item 2 is lost and the vehicle never re-requests: the item is
    # re-sent (after item_timeout_s, then every request_timeout_s) and, still no
    # request after 2 x request_timeout_s, the transfer starts again from MISSION_COUNT.
    items = sample_mission(6)
    config = plane(drop_first_request_for=frozenset({2}), rerequest_interval_s=30.0)
    with FakeVehicle(config) as vehicle:
        started = time.monotonic()
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert time.monotonic() - started < 5.0
        assert result.ok and result.verified, result.error
        assert vehicle.items_received.count(1) >= 3
        assert vehicle.counts_received == [6, 6]
        assert any("upload restarted with MISSION_COUNT: no request for" in w
                   and "after item 1" in w for w in result.warnings), result.warnings


def test_lost_final_ack_is_settled_by_the_read_back():
    items = sample_mission(6)
    options = replace(FAST, request_timeout_s=0.2, item_timeout_s=0.1)
    with FakeVehicle(plane(drop_final_ack=True)) as vehicle:
        result = upload_mission(vehicle.connection, items, options=options)
        assert result.ok and result.verified, result.error
        assert any("no MISSION_ACK after the last item" in w for w in result.warnings)
        assert vehicle.items_received.count(5) == 2  # sent, re-sent once, then read back
        # without a read-back there is nothing to settle it: re-sent until the stall
        # timeout, then a timeout
        quick = replace(options, verify=False, stall_timeout_s=1.0)
        result = upload_mission(vehicle.connection, items, options=quick)
        assert result.error_code == "TIMEOUT" and not result.accepted


def test_silent_vehicle_is_no_heartbeat():
    options = replace(FAST, heartbeat_timeout_s=0.8)
    with FakeVehicle(plane(silent=True)) as vehicle:
        result = upload_mission(vehicle.connection, sample_mission(5), options=options)
        assert result.error_code == "NO_HEARTBEAT" and not result.accepted


def test_faulty_vehicles_fail_alone_while_the_others_succeed():
    nan_items = sample_mission(6)
    nan_items[3] = replace(nan_items[3], z=math.nan)
    options = replace(FAST, request_timeout_s=0.25, stall_timeout_s=2.0)
    with FakeVehicle(plane()) as good, \
            FakeVehicle(plane(ignore_missions=True)) as deaf, \
            FakeVehicle(plane()) as picky, \
            MavsdkVehicle() as real1, MavsdkVehicle() as real2:
        missions = {"good": sample_mission(8), "deaf": sample_mission(8),
                    "picky": nan_items, "real1": sample_mission(8, vehicle_index=1),
                    "real2": sample_mission(8, vehicle_index=2)}
        connections = {"good": good.connection, "deaf": deaf.connection,
                       "picky": picky.connection, "real1": real1.connection,
                       "real2": real2.connection}
        started = time.monotonic()
        results = upload_missions(missions, connections, options=options)
        assert time.monotonic() - started < 6.0
        assert {name for name, r in results.items() if r.ok} == {"good", "real1", "real2"}
        assert results["deaf"].error_code == "TIMEOUT"
        assert results["picky"].error_code == "MAV_MISSION_INVALID_PARAM7"


def test_missing_and_shared_connections_fail_alone():
    items = sample_mission(5)
    with FakeVehicle(plane()) as vehicle:
        results = upload_missions(
            {"a": items, "b": items, "c": items},
            {"a": vehicle.connection, "b": vehicle.connection}, options=FAST)
        assert results["a"].ok, results["a"].error
        assert results["b"].error_code == "DUPLICATE_CONNECTION"
        assert results["c"].error_code == "NO_CONNECTION"


def test_px4_gets_no_home_item():
    items = sample_mission(6)
    config = plane(autopilot=PX4, params={})
    with FakeVehicle(config) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        assert result.autopilot == "px4" and result.items == 5
        assert vehicle.mission[0]["command"] == mavlink2.MAV_CMD_NAV_TAKEOFF
        # PX4's fixed-wing names differ and this fake has none: said so
        assert any("FW_AIRSPD_MIN/FW_AIRSPD_MAX did not answer" in w for w in result.warnings)


def test_only_a_home_item_is_never_sent_as_count_zero():
    items = sample_mission(4)[:1]
    with FakeVehicle(plane(autopilot=PX4)) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.error_code == "INVALID_MISSION"
        assert vehicle.counts_received == []


# -- speed preflight -----------------------------------------------------------
def test_speed_above_airspeed_max_is_refused_with_the_numbers():
    items = sample_mission(6, speed_mps=45.0)
    with FakeVehicle(plane()) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST, vehicle="uav1")
        assert result.error_code == "SPEED_OUT_OF_LIMITS" and result.stage == "preflight"
        assert "45 m/s" in result.error and "AIRSPEED_MIN..AIRSPEED_MAX = 9..22 m/s" in result.error
        assert vehicle.counts_received == []  # refused before any upload
        assert vehicle.config.params["AIRSPEED_MAX"][0] == 22.0


def test_set_speed_limits_raises_airspeed_max_then_uploads():
    items = sample_mission(6, speed_mps=45.4)
    options = replace(FAST, set_speed_limits=True)
    with FakeVehicle(plane()) as vehicle:
        result = upload_mission(vehicle.connection, items, options=options)
        assert result.ok, result.error
        # AIRSPEED_MAX is an integer parameter: rounded up so 45.4 fits
        assert vehicle.param_sets == [("AIRSPEED_MAX", 46.0)]
        assert any("AIRSPEED_MAX 22 -> 46" in w for w in result.warnings)


def test_speed_below_airspeed_min_is_refused_too():
    items = sample_mission(6, speed_mps=5.0)
    with FakeVehicle(plane()) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.error_code == "SPEED_OUT_OF_LIMITS" and "5 m/s" in result.error


def test_older_arduplane_parameter_names_are_used():
    items = sample_mission(6, speed_mps=30.0)
    config = plane(params={"ARSPD_FBW_MIN": (9.0, INT16), "ARSPD_FBW_MAX": (25.0, INT16)})
    with FakeVehicle(config) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.error_code == "SPEED_OUT_OF_LIMITS"
        assert "ARSPD_FBW_MIN..ARSPD_FBW_MAX = 9..25 m/s" in result.error


def test_plane_without_speed_parameters_gets_a_warning_naming_them():
    items = sample_mission(6, speed_mps=45.0)
    with FakeVehicle(plane(params={})) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        assert any("AIRSPEED_MIN/AIRSPEED_MAX" in w and "not checked" in w
                   for w in result.warnings)


def test_copter_speed_above_wpnav_speed_only_warns():
    items = sample_mission(6, speed_mps=12.0)
    config = plane(mav_type=QUADROTOR, params={"WPNAV_SPEED": (1000.0, REAL32)})
    with FakeVehicle(config) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        assert any("WPNAV_SPEED = 10 m/s" in w for w in result.warnings)


def test_copter_speed_above_wp_spd_only_warns():
    # ArduCopter 4.7+ renamed WPNAV_SPEED (cm/s) to WP_SPD (m/s)
    items = sample_mission(6, speed_mps=12.0)
    config = plane(mav_type=QUADROTOR, params={"WP_SPD": (10.0, REAL32)})
    with FakeVehicle(config) as vehicle:
        result = upload_mission(vehicle.connection, items, options=FAST)
        assert result.ok, result.error
        assert any("WP_SPD = 10 m/s" in w for w in result.warnings), result.warnings
