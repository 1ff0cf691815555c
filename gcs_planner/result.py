"""Plan result and its verification (docs/model.md "Verification and limits").

These are the types other packages may import from `gcs_planner`: frozen pydantic
models that serialise to `plan.json`. Local points are `[x_km, y_km, z_m]`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict

Point3 = tuple[float, float, float]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class FlightTrack:
    """A timed polyline one UAV flies.

    points_km: (M, 3) local vertices `[x_km, y_km, z_m]`, start first.
    times_s: (M,) time at each vertex, seconds from the common start, non-decreasing.
    Between vertices the UAV moves in a straight line at constant speed.
    cruise_start_index: the vertex where the takeoff climb ends; clearance and
    safe-height requirements apply from there on (before it the vehicle is climbing
    out from the ground and is only checked for staying above the terrain).
    ground_speed_mps: (M-1,) the ground speed flown on each segment when the timing
    model gave it (None: length / time). A plane cutting a corner on its arc takes
    less time over the two legs than length / speed (gcs_planner.timing, term 6): its
    turns are judged at this speed, not at the legs' apparent one.
    """

    uav_id: str
    points_km: np.ndarray
    times_s: np.ndarray
    cruise_start_index: int = 0
    ground_speed_mps: np.ndarray | None = None


class CostTerms(_Frozen):
    """Normalised terms of eq. (4) for one UAV's path (before the weights), the turn
    term (weighted with w2, docs/model.md "Turns") and the weighted total J."""

    fuel: float
    angle: float
    height: float
    threat: float
    coop: float
    total: float
    turn: float = 0.0


class UAVVerification(_Frozen):
    """Checks on the polyline the UAV will fly, sampled every <= 100 m."""

    uav_id: str
    samples: int
    min_clearance_m: float
    min_clearance_at_km: Point3
    max_climb_deg: float
    max_dive_deg: float
    inside_bounds: bool
    safe_height_m: float
    # The tightest corner: the tangent length its turn needs at the bank limit over
    # what its legs give (<= 1 flyable; 0 without corners or a bank limit).
    max_turn_need: float = 0.0
    # samples (every <= 25 m) of the polyline inside a no-fly or threat zone
    airspace_samples_inside: int = 0


class FleetVerification(_Frozen):
    uavs: list[UAVVerification]
    arrival_times_s: dict[str, float]
    arrival_time_s: float
    arrival_spread_s: float
    min_separation_m: float
    min_separation_pair: tuple[str, str] | None
    min_separation_at_s: float | None
    feasible: bool
    reasons: list[str]


class UAVPlan(_Frozen):
    id: str
    waypoints_km: list[Point3]  # start, P1..Pn, target
    # the same points in WGS84: (lat_deg, lon_deg, alt_amsl_m)
    waypoints_geodetic: list[Point3] | None = None
    length_m: float
    time_window_s: tuple[float, float]  # [L / vmax, L / vmin]
    speed_mps: float  # L / T*
    arrival_s: float
    hold_s: float = 0.0  # held before flying (the export: at the end of the climb) to meet T*
    costs: CostTerms
    convergence: list[float]  # this UAV's best J after each iteration


class GeodeticOrigin(_Frozen):
    """The local frame's origin (given or derived): altitude AMSL of z_m = 0."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


class PlanResult(_Frozen):
    scenario: str
    algorithm: str
    seed: int
    iterations: int
    population: int
    evaluations: int  # fleet-path evaluations of eq. (4), all UAVs counted
    cost: float  # fleet cost: sum of the UAVs' J
    uavs: list[UAVPlan]
    common_window_s: tuple[float, float] | None  # intersection of the windows, None if empty
    arrival_time_s: float  # T*
    convergence: list[float]  # fleet cost after each iteration
    verification: FleetVerification
    # What the repair pass after the optimizer changed (gcs_planner/repair.py), per UAV.
    repairs: list[str] = []
    elapsed_s: float
    origin: GeodeticOrigin | None = None
    terrain: dict | None = None  # what the terrain is (TerrainSurface.describe())
