"""The validity checks an exported `MissionSet` is judged by, for callers holding one.

The checks themselves live in the one validity checker (`gcs_planner.validity`, one
module a concern); these wrappers read a MissionSet's tracks, ground speeds and
arrivals into them.
"""

from __future__ import annotations

from gcs_planner.scenario import Scenario
from gcs_planner.terrain import terrain_for
from gcs_planner.validity.corner_timing import (
    GRAVITY_MPS2,
    PLANE_BANK_DEG,
    corner_reasons,
    corner_time_saved_s,
)
from gcs_planner.validity.takeoff_climb import (
    CLIMB_CLEARANCE_FRACTION,
    CLIMB_SAMPLE_M,
    climb_reasons,
)
from mission_export.missions.model import MissionSet, UAVMission

__all__ = ["CLIMB_CLEARANCE_FRACTION", "CLIMB_SAMPLE_M", "GRAVITY_MPS2", "PLANE_BANK_DEG",
           "corner_timing_error_s", "corner_timing_reasons", "takeoff_climb_reasons"]


def takeoff_climb_reasons(scenario: Scenario, missions: MissionSet) -> list[str]:
    """One infeasibility reason per UAV whose takeoff climb comes too close to the
    terrain (`gcs_planner.validity.takeoff_climb`); [] when every climb is clear."""
    return climb_reasons(terrain_for(scenario),
                         [m.track for m in missions.missions])


def corner_timing_error_s(mission: UAVMission) -> tuple[float, float]:
    """Estimated early arrival of a plane cutting the corners of its cruise, in s, and
    its sharpest heading change in degrees (`gcs_planner.validity.corner_timing`)."""
    return corner_time_saved_s(mission.track, mission.ground_speed_mps)


def corner_timing_reasons(scenario: Scenario, missions: MissionSet) -> list[str]:
    """A reason when corner cutting would spread the planes' arrivals by more than
    `limits.max_arrival_spread_s`; [] otherwise (and for multirotors)."""
    if missions.vehicle_type != "fixed_wing":
        return []
    return corner_reasons([m.track for m in missions.missions],
                          {m.uav_id: m.ground_speed_mps for m in missions.missions},
                          {m.uav_id: m.arrival_s for m in missions.missions},
                          scenario.limits.max_arrival_spread_s)
