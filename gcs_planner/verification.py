"""Verification of the polylines the autopilots will fly against the scenario's `limits`.

`verify_tracks(scenario, tracks)` is the one validity checker (`gcs_planner.validity`,
one check per concern) on timed polylines alone: no schedule, no vehicle profile, so
the checks that need them (takeoff climb, corner timing, speed limits) find nothing.
Works on any `FlightTrack`, not only the planner's own paths.
"""

from __future__ import annotations

from collections.abc import Sequence

from gcs_planner.result import FleetVerification, FlightTrack
from gcs_planner.scenario import Scenario
from gcs_planner.validity import check_plan
from gcs_planner.validity._geometry import SAMPLE_SPACING_M, sample_track
from gcs_planner.validity.separation import SEPARATION_STEP_M, pair_separation
from gcs_planner.validity.turns import TURN_TOLERANCE, turn_check

__all__ = ["SAMPLE_SPACING_M", "SEPARATION_STEP_M", "TURN_TOLERANCE", "pair_separation",
           "sample_track", "turn_check", "verify_tracks"]


def verify_tracks(scenario: Scenario, tracks: Sequence[FlightTrack]) -> FleetVerification:
    """Check the tracks the fleet will fly against the scenario's terrain, bounds and
    limits (`check_plan` without schedule or profile). Every track's uav_id must be a
    UAV of the scenario (ValueError otherwise). feasible is True when no reason was
    found; each reason names the UAV(s) and the numbers."""
    return check_plan(scenario, tracks)
