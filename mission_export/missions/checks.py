"""The validity checks an exported `MissionSet` is judged by, for callers holding one.

The checks themselves live in the one validity checker (`gcs_planner.validity`, one
module a concern); these wrappers read a MissionSet's tracks, ground speeds and
arrivals into them.
"""

from __future__ import annotations

from gcs_planner.scenario import Scenario
from gcs_planner.terrain import terrain_for
from gcs_planner.validity.takeoff_climb import (
    CLIMB_CLEARANCE_FRACTION,
    CLIMB_SAMPLE_M,
    climb_reasons,
)
from mission_export.missions.model import MissionSet

__all__ = ["CLIMB_CLEARANCE_FRACTION", "CLIMB_SAMPLE_M", "takeoff_climb_reasons"]


def takeoff_climb_reasons(scenario: Scenario, missions: MissionSet) -> list[str]:
    """One infeasibility reason per UAV whose takeoff climb comes too close to the
    terrain (`gcs_planner.validity.takeoff_climb`); [] when every climb is clear."""
    return climb_reasons(terrain_for(scenario),
                         [m.track for m in missions.missions])
