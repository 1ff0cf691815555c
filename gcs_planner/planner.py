"""`solve(scenario)`: plan the fleet's cooperative paths, schedule and verify them.

Steps: `optimize` (FleetObjective, eq. 4 -> optimizer, MP-CGWO by default -> the best
path of each UAV) -> the schedule (`gcs_planner.schedule.schedule_fleet`, here with the
paper's point-mass profile of sec. 3.3: windows [L / vmax, L / vmin], T*, v_i = L_i / T*)
-> the validity checker (`gcs_planner.validity.check_plan`) -> `plan_result`.
The pipeline (`api.pipeline`) runs the same steps with the routes and the vehicle
profile of the exported missions instead of the point-mass polylines.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs_planner.geo.frame import LocalFrame
from gcs_planner.objective import HOLD_RUN_MAX_FRACTION, FleetObjective, PathCosts
from gcs_planner.optimizers import OPTIMIZERS
from gcs_planner.optimizers.base import OptimizerResult
from gcs_planner.repair import pad_paths, repair_paths
from gcs_planner.result import (
    CostTerms,
    FleetVerification,
    FlightTrack,
    GeodeticOrigin,
    PlanResult,
    UAVPlan,
)
from gcs_planner.scenario import ALGORITHMS, Scenario
from gcs_planner.schedule import (
    FleetSchedule,
    Route,
    common_arrival_time,
    route_times,
    schedule_fleet,
    with_hold,
)
from gcs_planner.terrain import terrain_for
from gcs_planner.validity import check_plan
from gcs_planner.vehicles import POINT_MASS

# A padded path aims this share past the length it needs (the export's timing adds
# the takeoff and the acceptance radius; rounding), and as much short of vmax * T*.
PAD_MARGIN = 0.02

__all__ = ["Optimized", "common_arrival_time", "optimize", "path_routes", "plan_result",
           "solve", "tracks_at_speed"]


def path_routes(ids: list[str], paths: np.ndarray, hold_run_m: np.ndarray | None = None
                ) -> dict[str, Route]:
    """The optimizer's polylines (U, M, 3) as the paper's routes (sec. 3.3): cruised from
    the start at constant speed, no takeoff phase, no acceptance radius; clearance
    applies from P1 on (the start is on the ground). A hold is flown hold_run_m (U,)
    along the first leg (the end of the takeoff run, where the export holds; at most
    HOLD_RUN_MAX_FRACTION of the leg), at the start when not given."""
    routes = {}
    runs = np.zeros(len(ids)) if hold_run_m is None else hold_run_m
    for uid, path, run in zip(ids, paths, runs, strict=True):
        first_m = 1000.0 * float(np.hypot(*(path[1, :2] - path[0, :2])))
        f = min(float(run) / max(first_m, 1e-9), HOLD_RUN_MAX_FRACTION)
        routes[uid] = Route(points_km=path.copy(), cruise_start_index=0,
                            hold_s=np.zeros(len(path) - 1), takeoff_alt_m=0.0,
                            acceptance_radius_m=0.0, climb_end_index=1,
                            hold_point_km=path[0] + f * (path[1] - path[0]))
    return routes


def tracks_at_speed(ids: list[str], paths: np.ndarray, speed_mps: np.ndarray,
                    hold_s: np.ndarray | None = None, hold_run_m: np.ndarray | None = None
                    ) -> list[FlightTrack]:
    """Timed tracks of paths (U, M, 3) flown at constant ground speeds (U,) from t = 0
    (the point-mass model through the schedule's `route_times`). hold_s (U,): seconds
    a UAV holds, hold_run_m (U,) along its first leg (`path_routes`): a repeated
    vertex in its track."""
    routes = path_routes(ids, paths, hold_run_m)
    holds = np.zeros(len(ids)) if hold_s is None else hold_s
    tracks = []
    for uid, v, hold in zip(ids, speed_mps, holds, strict=True):
        route = with_hold(routes[uid], float(hold))
        tracks.append(FlightTrack(uav_id=uid, points_km=route.points_km,
                                  times_s=route_times(route, float(v), POINT_MASS, 0.0).times_s,
                                  cruise_start_index=route.checked_from_index))
    return tracks


@dataclass(frozen=True)
class Optimized:
    """What the optimizer found: paths (U, K+2, 3) and their costs (eq. 4)."""

    algorithm: str
    seed: int
    paths: np.ndarray
    run: OptimizerResult
    costs: PathCosts  # of `paths` (after the repair pass)
    coop: np.ndarray  # (U,)
    total: np.ndarray  # (U,) J
    repairs: list[str]
    hold_run_m: np.ndarray  # (U,) where on the first leg a hold is flown
    started: float


def optimize(scenario: Scenario, *, algorithm: str | None = None, seed: int | None = None,
             progress: Callable[[int, int], None] | None = None) -> Optimized:
    """Run `algorithm` (default scenario.planner.algorithm) with `seed` (default
    scenario.planner.seed) on the scenario's objective; progress(iteration, total)
    once per iteration."""
    settings = scenario.planner
    algorithm = settings.algorithm if algorithm is None else algorithm
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm: unknown {algorithm!r}; one of {', '.join(ALGORITHMS)}")
    seed = settings.seed if seed is None else int(seed)
    if seed < 0:
        raise ValueError(f"seed: must be >= 0, got {seed}")
    started = time.perf_counter()
    objective = FleetObjective.from_scenario(scenario)
    optimizer = OPTIMIZERS[algorithm](objective, settings.population, settings.iterations,
                                      np.random.default_rng(seed))
    run = optimizer.run(progress)
    paths = objective.decode(run.best_x[:, None, :])[:, 0]  # (U, K+2, 3)
    costs, coop, total = run.costs, run.coop, run.cost
    # The repair pass (gcs_planner/repair.py); the repaired paths are scored again.
    repaired, repairs = repair_paths(scenario, paths, objective.vmax_mps, objective.terrain)
    if repairs:
        paths = repaired
        costs = objective.path_costs_of(paths[:, None])
        coop = objective.coop(costs, costs)[:, 0]
        total = objective.total(costs, coop[:, None])[:, 0]
    # A UAV that may not hold long enough for T* gets a longer path (repair step 4):
    # aimed a little past vmin * (T* - its hold), within what vmax can fly. T* here is
    # the point-mass schedule's (the earliest common time, `common_arrival_time`).
    length = costs.length_m[:, 0]
    vmin, vmax = objective.vmin_mps, objective.vmax_mps
    holds_max = np.array(scenario.hold_limits_s(), dtype=np.float64)
    t_star, _ = common_arrival_time(length / vmax, length / vmin + holds_max)
    late = np.minimum(vmin * (t_star - holds_max) * (1.0 + PAD_MARGIN),
                      vmax * t_star * (1.0 - PAD_MARGIN))
    if np.any(length < vmin * (t_star - holds_max)):
        padded, pads = pad_paths(scenario, paths, np.where(length < late, late, 0.0), vmax,
                                 objective.terrain)
        if pads:
            paths, repairs = padded, repairs + pads
            costs = objective.path_costs_of(paths[:, None])
            coop = objective.coop(costs, costs)[:, 0]
            total = objective.total(costs, coop[:, None])[:, 0]
    return Optimized(algorithm=algorithm, seed=seed, paths=paths, run=run, costs=costs,
                     coop=coop, total=total, repairs=repairs,
                     hold_run_m=np.asarray(objective.hold_run_m, dtype=np.float64),
                     started=started)


def plan_result(scenario: Scenario, found: Optimized, schedule: FleetSchedule,
                verification: FleetVerification) -> PlanResult:
    """The PlanResult of `found` flown on `schedule`: the one place a plan's speeds,
    arrivals, windows and T* are written, all from the schedule."""
    run, costs = found.run, found.costs
    o = scenario.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    uavs = []
    for i, uav in enumerate(scenario.fleet):
        path = found.paths[i]
        lon, lat = frame.to_lonlat(path[:, 0], path[:, 1])
        geodetic = [(float(a), float(b), float(o.alt_amsl_m + z))
                    for a, b, z in zip(lat, lon, path[:, 2], strict=True)]
        terms = CostTerms(
            fuel=float(costs.fuel[i, 0]), angle=float(costs.angle[i, 0]),
            height=float(costs.height[i, 0]), threat=float(costs.threat[i, 0]),
            coop=float(found.coop[i]), turn=float(costs.turn[i, 0]),
            total=float(found.total[i]),
        )
        s = schedule.uav(uav.id)
        uavs.append(UAVPlan(
            id=uav.id, waypoints_km=[tuple(float(c) for c in p) for p in found.paths[i]],
            waypoints_geodetic=geodetic,
            length_m=float(costs.length_m[i, 0]),
            time_window_s=tuple(float(t) for t in s.time_window_s),
            speed_mps=float(s.speed_mps), arrival_s=float(s.arrival_s),
            hold_s=float(s.hold_s), costs=terms,
            convergence=[float(c) for c in run.convergence[:, i]],
        ))
    common = schedule.common_window_s
    settings = scenario.planner
    return PlanResult(
        scenario=scenario.name, algorithm=found.algorithm, seed=found.seed,
        iterations=settings.iterations, population=settings.population,
        evaluations=run.evaluations, cost=float(found.total.sum()), uavs=uavs,
        repairs=found.repairs,
        common_window_s=None if common is None else tuple(float(t) for t in common),
        arrival_time_s=float(schedule.t_star),
        convergence=[float(c) for c in run.fleet_convergence],
        verification=verification, elapsed_s=time.perf_counter() - found.started,
        origin=GeodeticOrigin(lat_deg=o.lat_deg, lon_deg=o.lon_deg, alt_amsl_m=o.alt_amsl_m),
        terrain=terrain_for(scenario).describe(),
    )


def solve(scenario: Scenario, *, algorithm: str | None = None, seed: int | None = None,
          progress: Callable[[int, int], None] | None = None) -> PlanResult:
    """Plan the scenario's fleet with `algorithm` (default scenario.planner.algorithm)
    and `seed` (default scenario.planner.seed). progress(iteration, total) is called
    once per iteration. Same scenario and seed: the same PlanResult but elapsed_s."""
    found = optimize(scenario, algorithm=algorithm, seed=seed, progress=progress)
    ids = [u.id for u in scenario.fleet]
    # an early UAV flies its slowest and holds the rest at P1, up to its longest hold
    schedule = schedule_fleet(path_routes(ids, found.paths, found.hold_run_m),
                              {u.id: u.speed_mps for u in scenario.fleet}, POINT_MASS, 0.0,
                              max_hold_s=dict(zip(ids, scenario.hold_limits_s(), strict=True)),
                              hold_step_s=0.0)
    tracks = [u.track() for u in schedule.uavs]
    verification = check_plan(scenario, tracks, schedule=schedule, profile=POINT_MASS)
    return plan_result(scenario, found, schedule, verification)
