"""Uploads through a lossy radio link: real MAVSDK vehicles (MissionRawServer) behind a
UDP proxy (`lossy_link.LossyLink`, fault injection) that drops, duplicates, reorders
and delays datagrams each way, a vehicle rebooting mid-upload, and one that comes
back with another system id. Up to 20 % loss uploads complete and read back what
was sent; beyond, and on a dead link, they end in a typed error within the
configured timeout."""

from __future__ import annotations

import threading
import time
from contextlib import ExitStack
from dataclasses import replace

import pytest

from mission_export.upload import (
    MissionTimeoutError,
    UploadOptions,
    VehicleSession,
    upload_mission,
    upload_missions,
)
from tests.fakes.sample_missions import sample_mission
from tests.mission_export.lossy_link import Faults, LossyLink
from tests.mission_export.mavsdk_vehicle import MavsdkVehicle
from tests.mission_export.test_upload_mavsdk import expected_on_generic, received_items

pytestmark = pytest.mark.timeout(120)

OPTIONS = UploadOptions(heartbeat_timeout_s=5.0, total_timeout_s=45.0)
TYPED_CODES = {"TIMEOUT", "NO_HEARTBEAT", "READBACK_MISMATCH"}


def radio(drop: float) -> Faults:
    """A lossy telemetry radio: `drop` each way, some duplicates, reordering, jitter."""
    return Faults(drop=drop, duplicate=0.05, reorder=0.05, delay_s=(0.0, 0.02))


def fleet_upload(n: int, items: int, faults: Faults, options: UploadOptions, seed: int):
    with ExitStack() as stack:
        vehicles = [stack.enter_context(MavsdkVehicle()) for _ in range(n)]
        links = [stack.enter_context(LossyLink(v.port, faults, seed=seed + i))
                 for i, v in enumerate(vehicles)]
        missions = {f"uav{i + 1}": sample_mission(items + 1, vehicle_index=i)
                    for i in range(n)}
        connections = {f"uav{i + 1}": link.connection for i, link in enumerate(links)}
        results = upload_missions(missions, connections, options=options)
        received = {}
        for i, vehicle in enumerate(vehicles):
            event = vehicle.wait_event("mission", timeout_s=0.5)
            # the last mission the vehicle reported (a restarted transfer reports again)
            while (later := vehicle.wait_event("mission", timeout_s=0.05)) is not None:
                event = later
            received[f"uav{i + 1}"] = event
        traces = {f"uav{i + 1}": link.describe() for i, link in enumerate(links)}
        stats = [link.stats for link in links]
    return missions, results, received, traces, stats


def test_six_vehicles_twenty_items_at_20_percent_loss_all_verified():
    missions, results, received, traces, stats = fleet_upload(6, 20, radio(0.2), OPTIONS,
                                                              seed=1)
    assert sum(s.dropped["up"] + s.dropped["down"] for s in stats) > 0
    for name, result in results.items():
        assert result.ok and result.verified, f"{result.error}\n{traces[name]}"
        assert result.items == 20
        assert result.elapsed_s <= OPTIONS.total_timeout_s
        event = received[name]
        assert event is not None and event["result"] == "SUCCESS"
        assert event["items"] == expected_on_generic(missions[name])


def test_ten_percent_loss_with_duplicates_and_reordering():
    faults = Faults(drop=0.1, duplicate=0.2, reorder=0.2, delay_s=(0.0, 0.03))
    missions, results, received, traces, _stats = fleet_upload(2, 20, faults, OPTIONS,
                                                               seed=11)
    for name, result in results.items():
        assert result.ok and result.verified, f"{result.error}\n{traces[name]}"
        assert received[name]["items"] == expected_on_generic(missions[name])


@pytest.mark.parametrize("drop", [0.3, 0.6])
def test_heavier_loss_succeeds_or_fails_typed_within_the_timeout(drop):
    options = replace(OPTIONS, total_timeout_s=12.0)
    missions, results, received, traces, _stats = fleet_upload(1, 20, radio(drop), options,
                                                               seed=21)
    for name, result in results.items():
        assert result.elapsed_s <= options.total_timeout_s * 1.1, traces[name]
        if result.ok:
            assert result.verified
            assert received[name]["items"] == expected_on_generic(missions[name])
        else:
            assert result.error_code in TYPED_CODES, result.error
            assert result.error.startswith(f"{name}: {result.stage}: {result.error_code}: ")


def test_dead_link_from_the_start_is_no_heartbeat_within_its_timeout():
    options = replace(OPTIONS, heartbeat_timeout_s=3.0)
    with MavsdkVehicle() as vehicle, LossyLink(vehicle.port, Faults(drop=1.0)) as link:
        started = time.monotonic()
        result = upload_mission(link.connection, sample_mission(21), options=options)
        elapsed = time.monotonic() - started
    assert result.error_code == "NO_HEARTBEAT" and not result.accepted
    assert elapsed <= options.heartbeat_timeout_s * 1.1


@pytest.mark.parametrize(("stall_s", "total_s"), [(3.0, 30.0), (30.0, 4.0)])
def test_link_dying_after_the_heartbeat_times_out_within_the_configured_timeout(
        stall_s, total_s):
    options = replace(OPTIONS, stall_timeout_s=stall_s, total_timeout_s=total_s)
    with MavsdkVehicle() as vehicle, LossyLink(vehicle.port) as link:
        started = time.monotonic()
        with VehicleSession.open(link.connection, vehicle="uav1", options=options) as session:
            link.set_faults(Faults(drop=1.0))
            with pytest.raises(MissionTimeoutError) as caught:
                session.upload(sample_mission(21))
        elapsed = time.monotonic() - started
    assert caught.value.code == "TIMEOUT" and caught.value.stage == "upload"
    assert elapsed <= min(stall_s + 1.0, total_s) * 1.1  # + the heartbeat wait
    expected = "total timeout" if total_s < stall_s else f"no MISSION_REQUEST in {stall_s:g} s"
    assert expected in str(caught.value)


def _wait_for_item_sent(link: LossyLink, seq: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for _at, direction, msg, fate in link.messages():
            if (direction == "up" and fate == "passed"
                    and msg.get_type() == "MISSION_ITEM_INT" and msg.seq >= seq):
                return
        time.sleep(0.01)
    raise AssertionError(f"item {seq} never went up:\n{link.describe()}")


def _upload_in_thread(connection: str, items, options: UploadOptions):  # noqa: ANN202
    box: dict = {}
    thread = threading.Thread(target=lambda: box.setdefault(
        "result", upload_mission(connection, items, options=options, vehicle="uav1")))
    thread.start()
    return thread, box


def test_vehicle_rebooting_mid_upload_gets_the_whole_mission():
    items = sample_mission(21)
    slow = Faults(delay_s=(0.04, 0.04))  # ~80 ms a round trip: the upload takes ~2 s
    with ExitStack() as stack:
        vehicle = stack.enter_context(MavsdkVehicle())
        link = stack.enter_context(LossyLink(vehicle.port, slow))
        thread, box = _upload_in_thread(link.connection, items, OPTIONS)
        _wait_for_item_sent(link, 6, timeout_s=15.0)
        vehicle.kill()  # power lost mid-transfer
        rebooted = stack.enter_context(MavsdkVehicle(port=vehicle.port))
        thread.join(timeout=OPTIONS.total_timeout_s + 5)
        result = box["result"]
        assert result.ok and result.verified, f"{result.error}\n{link.describe()}"
        assert any("upload restarted" in w for w in result.warnings), result.warnings
        assert received_items(rebooted) == expected_on_generic(items)


def test_vehicle_coming_back_with_another_system_id_is_a_clear_timeout():
    items = sample_mission(21)
    # the stall timeout must outlast the new vehicle's start (MAVSDK takes seconds on a
    # loaded machine) for its heartbeat to be heard and named
    options = replace(OPTIONS, stall_timeout_s=10.0, total_timeout_s=30.0)
    slow = Faults(delay_s=(0.04, 0.04))
    with ExitStack() as stack:
        vehicle = stack.enter_context(MavsdkVehicle(system_id=1))
        link = stack.enter_context(LossyLink(vehicle.port, slow))
        thread, box = _upload_in_thread(link.connection, items, options)
        _wait_for_item_sent(link, 6, timeout_s=15.0)
        vehicle.kill()
        other = stack.enter_context(MavsdkVehicle(port=vehicle.port, system_id=2))
        thread.join(timeout=options.total_timeout_s + 5)
        result = box["result"]
        assert result.error_code == "TIMEOUT" and not result.accepted
        assert result.system_id == 1
        assert "heard vehicle heartbeats from system 2 instead of 1" in result.error
        assert other.wait_event("mission", timeout_s=0.2) is None  # nothing went to it


def test_a_vehicle_with_another_system_id_from_the_start_is_targeted_by_it():
    with MavsdkVehicle(system_id=42) as vehicle, LossyLink(vehicle.port, radio(0.1)) as link:
        items = sample_mission(11)
        result = upload_mission(link.connection, items, options=OPTIONS)
        assert result.ok and result.verified, f"{result.error}\n{link.describe()}"
        assert result.system_id == 42
        assert received_items(vehicle) == expected_on_generic(items)
