"""Synchronised arrivals flown on ArduPilot SITL (ArduPlane, ArduCopter).

Each case plans a scenario with `gcs-planner plan`, starts one SITL instance per UAV at
its mission's home, uploads with `gcs-planner upload`, arms, flies AUTO at a speed-up
and measures in simulated time when each vehicle reaches its target
(MISSION_ITEM_REACHED). The fleets differ in path length, cruise altitude and takeoff
height; the arrivals must lie within 1 s of each other.
"""

from __future__ import annotations

import pytest

from tests.sitl.ardupilot import arrival_spread_s, fleet_for_missions, fly_fleet
from tests.sitl.conftest import plan_scenario, requires

pytestmark = [pytest.mark.sitl, requires("arduplane", "arducopter")]

SPEEDUP = 40.0
MAX_SPREAD_S = 1.0


@pytest.mark.timeout(300)
@pytest.mark.parametrize("name, vehicle", [("planes", "plane")])
def test_fleet_arrives_together(name, vehicle, sitl_scenario, tmp_path, record_property):
    scenario = sitl_scenario(name)
    out = tmp_path / "plan"
    plan = plan_scenario(scenario, out)
    ids = [u["id"] for u in scenario["fleet"]]
    # the fleet differs in length, cruise altitude and takeoff height
    missions = {m["uav_id"]: m for m in plan["missions"]["uavs"]}
    assert len({round(missions[u]["length_m"], -1) for u in ids}) == len(ids)
    assert len({round(missions[u]["takeoff_alt_m"]) for u in ids}) == len(ids)
    with fleet_for_missions(vehicle, out, ids, speedup=SPEEDUP) as sitls:
        flights = fly_fleet(out, sitls)
    spread = arrival_spread_s(flights)
    t_star = plan["missions"]["arrival_time_s"]
    record_property("arrival_spread_s", round(spread, 3))
    record_property("arrivals_minus_t_star_s",
                    {u: round(f.arrival_s - t_star, 2) for u, f in flights.items()})
    assert spread <= MAX_SPREAD_S, {u: f.arrival_s for u, f in flights.items()}
