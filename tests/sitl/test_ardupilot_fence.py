"""ArduPlane SITL keeps the geofence `gcs-planner upload` sends beside the mission: the
command reads both back, and a raw MAVLink download of the autopilot's fence store
(mission_type FENCE, on its other serial port) gives the fence of the .plan file.
(ArduPlane's FENCE_TOTAL counts its own storage records, not the items: not compared.)"""

from __future__ import annotations

import json

import pytest
from pymavlink import mavutil

from mission_export.fence import fence_from_items, fence_items
from mission_export.qgc_plan import read_plan
from mission_export.upload.compare import item_from_message
from tests.sitl.ardupilot import start_for_mission
from tests.sitl.conftest import plan_scenario, requires
from tests.sitl.harness import ROOT, MavLink, run_upload

pytestmark = [pytest.mark.sitl, requires("arduplane")]

SCENARIO = ROOT / "scenarios" / "fort-worth-airspace.json"


def _download_fence(link: MavLink, wall_s: float = 10.0) -> list:
    """MISSION_REQUEST_LIST / MISSION_REQUEST_INT with mission_type FENCE, raw pymavlink."""
    m = link.mav.mav
    fence_type = mavutil.mavlink.MAV_MISSION_TYPE_FENCE
    m.mission_request_list_send(link.target_system, link.target_component, fence_type)
    count = link.pump(wall_s, lambda x: x.get_type() == "MISSION_COUNT"
                      and getattr(x, "mission_type", 0) == fence_type)
    assert count is not None, "no MISSION_COUNT for the fence"
    items = []
    for seq in range(count.count):
        m.mission_request_int_send(link.target_system, link.target_component, seq, fence_type)
        msg = link.pump(wall_s, lambda x, seq=seq: x.get_type() == "MISSION_ITEM_INT"
                        and x.seq == seq)
        assert msg is not None, f"no fence item {seq}"
        items.append(item_from_message(msg))
    m.mission_ack_send(link.target_system, link.target_component,
                       mavutil.mavlink.MAV_MISSION_ACCEPTED, fence_type)
    return items


@pytest.mark.timeout(60)
def test_arduplane_stores_and_returns_the_uploaded_fence(tmp_path):
    scenario = json.loads(SCENARIO.read_text())
    dem = scenario["terrain"]["dem"]
    dem["path"] = str(SCENARIO.parent / dem["path"])
    scenario["planner"].update(iterations=40, population=12)
    out = tmp_path / "plan"
    plan = plan_scenario(scenario, out)
    uav = plan["uavs"][0]["id"]
    fence = read_plan(out / f"{uav}.plan").fence
    n = len(fence_items(fence))
    assert n >= 32 + 4  # the bounds (32 vertices) and at least the stadium's 4
    with start_for_mission("plane", out / f"{uav}.waypoints") as sitl:
        done = run_upload(out, {uav: sitl.upload_connection}, timeout_s=40,
                          extra_args=["--set-speed-limits"])  # 40-60 m/s planes
        assert done.returncode == 0, done.stdout + done.stderr
        assert f"fence {n} items verified" in done.stdout, done.stdout
        link = MavLink(sitl.connection, label="check")
        try:
            link.wait_heartbeat()
            assert fence_from_items(_download_fence(link)) == fence_from_items(
                fence_items(fence))
        finally:
            link.close()
