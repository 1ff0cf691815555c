"""Synchronised arrivals flown on ArduPilot SITL (ArduPlane, ArduCopter), calm and windy.

Each case plans a scenario with `gcs-planner plan`, starts one SITL instance per UAV at
its mission's home (with the scenario's wind as SIM_WIND_SPD / SIM_WIND_DIR), uploads
with `gcs-planner upload`, arms, flies AUTO at a speed-up and measures in simulated time
when each vehicle reaches its target (MISSION_ITEM_REACHED). The fleets differ in path
length, cruise altitude and takeoff height; the arrivals must lie within 1 s of each
other. `bench/bench_sitl_sync.py` flies the same cases and prints the figures.
"""

from __future__ import annotations

import pytest

from tests.sitl.ardupilot import fly_scenario
from tests.sitl.conftest import load_sitl_scenario, requires

pytestmark = [pytest.mark.sitl, requires("arduplane", "arducopter")]

SPEEDUP = 40.0
MAX_SPREAD_S = 1.0
WIND = {"speed_mps": 5.0, "from_deg": 250.0}
# the same fleets, calm and in a 5 m/s wind from 250 deg
CASES = {
    "planes-calm": ("planes", None),
    "copters-calm": ("copters", None),
    "planes-wind": ("planes", WIND),
    "copters-wind": ("copters", WIND),
}


@pytest.mark.timeout(300)
@pytest.mark.parametrize("case", list(CASES))
def test_fleet_arrives_together(case, tmp_path, record_property):
    name, wind = CASES[case]
    scenario = load_sitl_scenario(name)
    if wind is not None:
        scenario["wind"] = wind
    flown = fly_scenario(scenario, tmp_path, speedup=SPEEDUP)
    missions = {m["uav_id"]: m for m in flown.plan["missions"]["uavs"]}
    ids = list(flown.flights)
    # the fleet differs in length and takeoff height
    assert len({round(missions[u]["length_m"], -1) for u in ids}) == len(ids)
    assert len({round(missions[u]["takeoff_alt_m"]) for u in ids}) == len(ids)
    record_property("arrival_spread_s", round(flown.spread_s, 3))
    record_property("arrival_minus_t_star_s",
                    {u: round(v, 2) for u, v in flown.offsets_s().items()})
    assert flown.spread_s <= MAX_SPREAD_S, flown.offsets_s()
