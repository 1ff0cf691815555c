"""Scenarios that cannot work are refused when read (HTTP 422 / exit 2), with the numbers."""

import pytest

from gcs_planner.scenario import ScenarioError
from gcs_planner.vehicles import FIXED_WING
from tests.gcs_planner.conftest import flat_scenario

UAV = {"id": "p", "start": [5, 5, 0], "target": [45, 5, 100], "speed_mps": [40, 50],
       "safe_height_m": 50}


def test_a_target_below_the_minimum_clearance():
    with pytest.raises(ScenarioError, match=r"fleet.0.target \(p\) \[45.0, 5.0, 20.0\] is 20.0 m "
                       r"above the terrain, below limits.min_clearance_m 30 m"):
        flat_scenario([{**UAV, "target": [45, 5, 20]}])
    flat_scenario([{**UAV, "target": [45, 5, 20]}], limits={"min_clearance_m": 15})


def test_a_start_neither_on_the_ground_nor_at_the_clearance():
    with pytest.raises(ScenarioError, match=r"fleet.0.start \(p\) \[5.0, 5.0, 12.0\] is 12.0 m "
                       r"above the terrain: neither on the ground \(within 5 m\) nor at"):
        flat_scenario([{**UAV, "start": [5, 5, 12]}])
    flat_scenario([{**UAV, "start": [5, 5, 2]}])  # on the ground
    flat_scenario([{**UAV, "start": [5, 5, 80]}])  # airborne


def test_speeds_the_vehicle_cannot_fly():
    with pytest.raises(ScenarioError, match=r"fleet.0.speed_mps \(p\) \[40, 50\] m/s: a "
                       r"multirotor is commanded \[0.5, 20\] m/s speed"):
        flat_scenario([UAV], mission={"vehicle_type": "multirotor"})
    lo, hi = FIXED_WING.speed_limits_mps
    with pytest.raises(ScenarioError, match=r"\[120, 130\] m/s: a fixed_wing is commanded "
                       rf"\[{lo:g}, {hi:g}\] m/s airspeed"):
        flat_scenario([{**UAV, "speed_mps": [120, 130]}])


def test_speeds_above_what_the_vehicle_really_flies_or_its_own_limits():
    copter = {**UAV, "speed_mps": [10, 15], "target": [45, 5, 40], "safe_height_m": 30}
    # ArduCopter accepts 10-15 m/s, but the quad flies no faster than its top speed
    with pytest.raises(ScenarioError, match=r"fleet.0.speed_mps \(p\) \[10, 15\] m/s: the "
                       r"ardupilot multirotor flies no faster than 9.5 m/s \(its top speed\)"):
        flat_scenario([copter], mission={"vehicle_type": "multirotor"})
    flat_scenario([{**copter, "speed_mps": [8, 15]}], mission={"vehicle_type": "multirotor"})
    # each UAV against its own vehicle: 14 m/s is within ArduCopter's limits, not PX4's
    px4 = {**copter, "speed_mps": [5, 14], "vehicle": "px4-quad"}
    with pytest.raises(ScenarioError, match=r"fleet.0.speed_mps \(p\) \[5, 14\] m/s: a "
                       r"multirotor is commanded \[0.5, 12\] m/s speed"):
        flat_scenario([px4], mission={"vehicle_type": "multirotor"})
    flat_scenario([{**px4, "vehicle": "arducopter"}], mission={"vehicle_type": "multirotor"})


def test_windows_that_cannot_meet_even_with_the_holds_allowed():
    near = {**UAV, "id": "near", "target": [10, 5, 100]}
    far = {**UAV, "id": "far", "start": [5, 20, 0], "target": [95, 20, 100]}
    flat_scenario([near, far])  # near may hold as long as it needs
    # far arrives no earlier than 90 km / 50 m/s = 1800 s; near's longest path in
    # its corridor takes ~11.5 km / 40 m/s = 287 s, plus at most 600 s of hold
    with pytest.raises(ScenarioError, match=r"fleet: the time windows cannot meet: far arrives "
                       r"no earlier than 1800 s \(90.0 km straight at 50 m/s\), near no later "
                       r"than \d+ s .* a hold of at most 600 s"):
        flat_scenario([near, far], mission={"max_hold_s": 600})
    with pytest.raises(ScenarioError, match=r'no hold \(mission.window_gap "refuse"\)'):
        flat_scenario([near, far], mission={"window_gap": "refuse"})
    flat_scenario([{**near, "max_hold_s": 2000}, far], mission={"max_hold_s": 600})
