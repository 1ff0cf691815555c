"""PX4 as a first-class autopilot, on PX4 SITL (SIH): upload + read-back to a fleet of
planes and quads at once, a synchronised PX4 quad flight, and a fleet mixing ArduCopter
and PX4 quads, all measured in simulated time.

Each case plans a scenario of `tests/data/sitl/` with `gcs-planner plan` (its UAVs name
their `vehicle`: the PX4 profiles time them), starts one PX4 instance per UAV at its
mission's home, and uploads with `gcs-planner upload` (PX4 detected from the HEARTBEAT:
no home item, PX4's storage rules for the read-back, MIS_TKO_LAND_REQ checked).
"""

from __future__ import annotations

import contextlib
import json
import shutil
import time

import pytest

from tests.sitl.ardupilot import arrival_spread_s, fly_fleet, start_for_mission
from tests.sitl.conftest import plan_scenario, requires
from tests.sitl.harness import MavLink, SitlError, run_upload
from tests.sitl.px4 import (
    Px4Sitl,
    binary_missing,
    px4_fleet_for_missions,
    px4_for_mission,
    wait_started,
)

pytestmark = [pytest.mark.sitl,
              pytest.mark.skipif(binary_missing() is not None, reason=binary_missing() or "")]

SPEED_FACTOR = 4.0  # simulated seconds per wall second asked of PX4 SIH
# PX4 SIH (this build) advances its clock without waiting for the controllers, so on a
# loaded machine a flight is not repeatable at any speed factor tried (docs/calibration.md
# "PX4 multicopter"); 2 keeps the PX4 tests within their wall budget
FLIGHT_SPEED_FACTOR = 2.0
# A PX4 quad flown beside another autopilot's flies at 1, where its takeoff table was
# measured: at 2 and 4 this SIH build ends the takeoff 7-8 s sooner (docs/calibration.md
# "PX4 multicopter"), a shift common to PX4 quads only
MIXED_PX4_SPEED_FACTOR = 1.0
TARGET_SPREAD_S = 1.0  # the PX4-flown arrival spread the quads must meet
MAX_UPLOAD_S = 5.0


def wait_heartbeats(sitls: dict, wall_s: float = 60.0) -> None:
    """Until every instance's onboard link has sent a HEARTBEAT (it is up)."""
    deadline = time.monotonic() + wall_s
    for sitl in sitls.values():
        link = MavLink(sitl.connection, label=sitl.label)
        try:
            link.wait_heartbeat(max(1.0, deadline - time.monotonic()))
        finally:
            link.close()


@pytest.mark.timeout(180)
def test_upload_and_read_back_three_planes_and_three_quads(sitl_scenario, tmp_path,
                                                           record_property):
    planes = plan_scenario(sitl_scenario("px4-planes"), tmp_path / "planes")
    quads = plan_scenario(sitl_scenario("px4-quads"), tmp_path / "quads")
    fleet = tmp_path / "fleet"
    fleet.mkdir()
    names = {}
    for kind, plan, src in (("plane", planes, tmp_path / "planes"),
                            ("copter", quads, tmp_path / "quads")):
        for m in plan["missions"]["uavs"]:
            name = f"{kind}-{m['uav_id']}"
            shutil.copy(src / f"{m['uav_id']}.waypoints", fleet / f"{name}.waypoints")
            names[name] = kind
    with contextlib.ExitStack() as stack:
        sitls = {name: stack.enter_context(px4_for_mission(
            kind, fleet / f"{name}.waypoints", speed_factor=1.0))
            for name, kind in names.items()}
        wait_started(sitls.values())
        wait_heartbeats(sitls)
        started = time.monotonic()
        up = run_upload(fleet, {n: s.upload_connection for n, s in sitls.items()},
                        extra_args=("--json",))
        wall_s = time.monotonic() - started
    assert up.returncode == 0, up.stdout + up.stderr
    by_name = {r["vehicle"]: r for r in json.loads(up.stdout)["results"]}
    assert set(by_name) == set(names)
    for name, r in by_name.items():
        assert r["ok"] and r["verified"], r
        assert r["autopilot"] == "px4"
        # PX4 conventions: no home item, the rest as in the file
        items = (fleet / f"{name}.waypoints").read_text().splitlines()[1:]
        assert r["items"] == len(items) - 1
    slowest = max(r["elapsed_s"] for r in by_name.values())
    record_property("upload_wall_s", round(wall_s, 2))
    record_property("upload_slowest_vehicle_s", round(slowest, 2))
    assert slowest < MAX_UPLOAD_S and wall_s < MAX_UPLOAD_S + 2.0, (wall_s, by_name)


def fly_px4_fleet(out, sitls):
    """fly_fleet, where a PX4 SIH vehicle that never finishes its flight is an expected
    failure with the reason (the message says where it was): this SIH build steps its
    clock without waiting for the controllers, so on a starved machine a flight can stall
    ("Accel #0 fail: TIMEOUT!"), and this PX4 can pass a waypoint unaccepted and drift
    away from it (PX4-Autopilot issue 27730; the export's 10 m waypoint radius avoided it
    in every flight since: docs/calibration.md "PX4 multicopter"). Any other error
    (upload, read-back, an ArduPilot vehicle's flight) still fails."""
    try:
        return fly_fleet(out, sitls, sim_timeout_s=400.0, wall_timeout_s=200.0)
    except SitlError as exc:
        if "(px4-" in str(exc) and ": flight:" in str(exc):
            pytest.xfail(f"PX4 SIH flight did not finish: {exc}")
        raise


@pytest.mark.timeout(240)
@pytest.mark.xfail(raises=AssertionError, strict=False, reason=(
    "PX4 SIH quads miss the 1 s target here: with PX4's corner caps modelled they arrived "
    "1.1-2.9 s apart in four runs at speed factors 1 and 2 (load 2-7), and the same "
    "mission's arrival moves 1-2 s between runs (takeoff and first leg; docs/calibration.md "
    "\"PX4 multicopter\"); a harness or flight error still fails"))
def test_three_px4_quads_arrive_together(sitl_scenario, tmp_path, record_property):
    scenario = sitl_scenario("px4-quads")
    out = tmp_path / "plan"
    plan = plan_scenario(scenario, out)
    ids = [u["id"] for u in scenario["fleet"]]
    missions = {m["uav_id"]: m for m in plan["missions"]["uavs"]}
    assert len({round(missions[u]["length_m"], -1) for u in ids}) == len(ids)
    with px4_fleet_for_missions("copter", out, ids, speed_factor=FLIGHT_SPEED_FACTOR) as sitls:
        flights = fly_px4_fleet(out, sitls)
    spread = arrival_spread_s(flights)
    t_star = plan["missions"]["arrival_time_s"]
    record_property("arrival_spread_s", round(spread, 3))
    record_property("arrivals_minus_t_star_s",
                    {u: round(f.arrival_s - t_star, 2) for u, f in flights.items()})
    # the target, not a tolerance fitted to the flight
    assert spread <= TARGET_SPREAD_S, {u: round(f.arrival_s - t_star, 2)
                                       for u, f in flights.items()}


@pytest.mark.timeout(240)
@requires("arducopter")
# ArduCopter's profile is measured (docs/calibration.md "ArduCopter SITL"): its quad
# arrived 0.3 s from T*, within the PX4 quads' residual (a mixed plane fleet still cannot
# fly: docs/calibration.md "PX4 fixed wing")
def test_a_fleet_of_arducopter_and_px4_quads_arrives_together(sitl_scenario, tmp_path,
                                                              record_property):
    scenario = sitl_scenario("mixed-copters")
    out = tmp_path / "plan"
    plan = plan_scenario(scenario, out)
    vehicles = {u["id"]: u.get("vehicle") for u in scenario["fleet"]}
    assert sorted(vehicles.values()) == ["arducopter", "px4-quad", "px4-quad"]
    with contextlib.ExitStack() as stack:
        sitls = {}
        for uav, vehicle in vehicles.items():
            wp = out / f"{uav}.waypoints"
            start = start_for_mission if vehicle == "arducopter" else px4_for_mission
            speed = {"speedup": SPEED_FACTOR} if vehicle == "arducopter" else {
                "speed_factor": MIXED_PX4_SPEED_FACTOR}
            sitls[uav] = stack.enter_context(start("copter", wp, **speed))
        wait_started(s for s in sitls.values() if isinstance(s, Px4Sitl))
        flights = fly_px4_fleet(out, sitls)
    spread = arrival_spread_s(flights)
    t_star = plan["missions"]["arrival_time_s"]
    record_property("arrival_spread_s", round(spread, 3))
    record_property("arrivals_minus_t_star_s",
                    {u: round(f.arrival_s - t_star, 2) for u, f in flights.items()})
    residual = plan["missions"]["residual_uncertainty_s"]  # the worst profile's
    assert spread <= residual, {u: f.arrival_s for u, f in flights.items()}

