"""`solve(scenario)`: plan the fleet's cooperative paths and verify them.

Pipeline: FleetObjective (eq. 4) -> optimizer (MP-CGWO by default) -> the best path
of each UAV -> time windows [L / vmax, L / vmin], the common arrival time T* and the
speeds v_i = L_i / T* (sec. 3.3) -> the tracks flown at those speeds -> verification.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from gcs_planner.objective import HOLD_RUN_MAX_FRACTION, FleetObjective
from gcs_planner.optimizers import OPTIMIZERS
from gcs_planner.repair import pad_paths, repair_paths
from gcs_planner.result import CostTerms, FlightTrack, PlanResult, UAVPlan
from gcs_planner.scenario import ALGORITHMS, Scenario
from gcs_planner.verification import verify_tracks

# A padded path aims this share past the length it needs (the export's timing adds
# the takeoff and the acceptance radius; rounding), and as much short of vmax * T*.
PAD_MARGIN = 0.02


def common_arrival_time(lo_s: np.ndarray, hi_s: np.ndarray
                        ) -> tuple[float, tuple[float, float] | None]:
    """T* and the intersection of the windows [lo, hi] (U,) (None if empty).

    T* is the earliest time in the intersection (issue 3; the mission export uses the
    same rule on the exported polylines): the slowest-to-arrive UAV flies at its vmax.
    With no intersection it is the same earliest time the slowest UAV can make (the
    others then fly at their minimum speed and arrive early).
    """
    start, end = float(lo_s.max()), float(hi_s.min())
    return start, ((start, end) if start <= end else None)


def tracks_at_speed(ids: list[str], paths: np.ndarray, speed_mps: np.ndarray,
                    hold_s: np.ndarray | None = None, hold_run_m: np.ndarray | None = None
                    ) -> list[FlightTrack]:
    """Timed tracks of paths (U, M, 3) flown at constant speeds (U,) from t = 0.

    hold_s (U,): seconds a UAV holds, hold_run_m (U,) this far along its first leg
    (the end of the takeoff climb, where the export holds; 0 if not given): a
    repeated vertex in its track."""
    tracks = []
    u = len(ids)
    holds = np.zeros(u) if hold_s is None else hold_s
    runs = np.zeros(u) if hold_run_m is None else hold_run_m
    for uid, path, v, hold, run in zip(ids, paths, speed_mps, holds, runs, strict=True):
        pts, cruise = path.copy(), 1
        if hold > 0.0:
            first_m = 1000.0 * float(np.hypot(*(path[1, :2] - path[0, :2])))
            f = min(run / max(first_m, 1e-9), HOLD_RUN_MAX_FRACTION)
            end = path[0] + f * (path[1] - path[0])
            pts, cruise = np.insert(pts, 1, [end, end], axis=0), 3
        d = np.diff(pts, axis=0)
        d[:, :2] *= 1000.0
        t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(d, axis=1)) / v])
        if hold > 0.0:
            t[2:] += hold
        tracks.append(FlightTrack(uav_id=uid, points_km=pts, times_s=t,
                                  cruise_start_index=cruise))
    return tracks


def solve(scenario: Scenario, *, algorithm: str | None = None, seed: int | None = None,
          progress: Callable[[int, int], None] | None = None) -> PlanResult:
    """Plan the scenario's fleet with `algorithm` (default scenario.planner.algorithm)
    and `seed` (default scenario.planner.seed). progress(iteration, total) is called
    once per iteration. Same scenario and seed: the same PlanResult but elapsed_s."""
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
    length = costs.length_m[:, 0]
    # The flying windows [L / vmax, L / vmin] (sec. 3.3) and their intersection; T*
    # is chosen in the windows opened above by each UAV's longest hold.
    lo, hi = length / objective.vmax_mps, length / objective.vmin_mps
    _, window = common_arrival_time(lo, hi)
    holds_max = np.array(scenario.hold_limits_s(), dtype=np.float64)
    t_star, _ = common_arrival_time(lo, hi + holds_max)
    # A UAV that may not hold long enough for T* gets a longer path (repair step 4):
    # aimed a little past vmin * (T* - its hold), within what vmax can fly.
    vmin, vmax = objective.vmin_mps, objective.vmax_mps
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
            length = costs.length_m[:, 0]
            lo, hi = length / vmax, length / vmin
            _, window = common_arrival_time(lo, hi)
            t_star, _ = common_arrival_time(lo, hi + holds_max)
    speed = np.clip(length / t_star, objective.vmin_mps, objective.vmax_mps)
    # An early UAV flies its slowest and holds the rest (as the export does).
    hold = np.minimum(np.maximum(t_star - length / speed, 0.0), holds_max)
    hold[hold < 1e-9] = 0.0
    arrival = length / speed + hold
    ids = [u.id for u in scenario.fleet]
    verification = verify_tracks(scenario, tracks_at_speed(ids, paths, speed, hold,
                                                           objective.hold_run_m))

    uavs = []
    for i, uid in enumerate(ids):
        terms = CostTerms(
            fuel=float(costs.fuel[i, 0]), angle=float(costs.angle[i, 0]),
            height=float(costs.height[i, 0]), threat=float(costs.threat[i, 0]),
            coop=float(coop[i]), turn=float(costs.turn[i, 0]), total=float(total[i]),
        )
        uavs.append(UAVPlan(
            id=uid, waypoints_km=[tuple(float(c) for c in p) for p in paths[i]],
            length_m=float(length[i]), time_window_s=(float(lo[i]), float(hi[i])),
            speed_mps=float(speed[i]), arrival_s=float(arrival[i]), hold_s=float(hold[i]),
            costs=terms,
            convergence=[float(c) for c in run.convergence[:, i]],
        ))
    return PlanResult(
        scenario=scenario.name, algorithm=algorithm, seed=seed,
        iterations=settings.iterations, population=settings.population,
        evaluations=run.evaluations, cost=float(total.sum()), uavs=uavs, repairs=repairs,
        common_window_s=window, arrival_time_s=t_star,
        convergence=[float(c) for c in run.fleet_convergence],
        verification=verification, elapsed_s=time.perf_counter() - started,
    )
