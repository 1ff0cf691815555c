"""Separation: no two UAVs closer than `limits.min_separation_m` while both fly their
schedules, computed exactly on the piecewise-linear motion (both UAVs move in straight
lines between the merged vertex times, so the distance's minimum on each piece is
closed-form). UAVs sent to one target are not compared near it
(`limits.shared_target_radius_m`)."""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.pair_bounds import separation_lower_bounds
from gcs_planner.result import FlightTrack
from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import max_speed_mps, positions_m, to_metres

ORDER = 50
# Time-grid pieces short enough that the shared-target exemption (judged at each
# piece's midpoint) is accurate to a few tens of metres.
SEPARATION_STEP_M = 50.0


def _positions_m(track: FlightTrack, times: np.ndarray) -> np.ndarray:
    return positions_m(track.points_km, track.times_s, times)


def _max_speed_mps(track: FlightTrack) -> float:
    return max_speed_mps(track.points_km, track.times_s)


def pair_separation(a: FlightTrack, b: FlightTrack, shared_radius_m: float
                    ) -> tuple[float, float] | None:
    """Minimum distance (m) between two UAVs while both fly, and when (s).

    Both are checked over the times both tracks cover. If their final points are
    within shared_radius_m of each other (one target for both), moments when both are
    within shared_radius_m of their final points are not counted. None: nothing to
    compare (no common time, or all of it exempt).
    """
    ta = np.asarray(a.times_s, dtype=np.float64)
    tb = np.asarray(b.times_s, dtype=np.float64)
    t0, t1 = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if t1 < t0:
        return None
    speed = max(_max_speed_mps(a), _max_speed_mps(b), 1e-9)
    steps = int(min(max(math.ceil((t1 - t0) * speed / SEPARATION_STEP_M), 1), 200_000))
    grid = np.linspace(t0, t1, steps + 1)
    inner = np.concatenate([ta, tb])
    times = np.unique(np.concatenate([grid, inner[(inner > t0) & (inner < t1)]]))
    pa = _positions_m(a, times)
    pb = _positions_m(b, times)
    rel = pb - pa
    if len(times) == 1:
        dist = np.linalg.norm(rel, axis=1)
        s = np.zeros(1)
        keep = np.ones(1, dtype=bool)
        t_min = times
    else:
        p0, d = rel[:-1], np.diff(rel, axis=0)
        dd = np.einsum("ij,ij->i", d, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(dd > 0.0, np.clip(-np.einsum("ij,ij->i", p0, d) / dd, 0.0, 1.0), 0.0)
        closest = p0 + s[:, None] * d
        dist = np.linalg.norm(closest, axis=1)
        t_min = times[:-1] + s * np.diff(times)
        keep = np.ones(len(dist), dtype=bool)
        end_a = to_metres(np.asarray(a.points_km))[-1]
        end_b = to_metres(np.asarray(b.points_km))[-1]
        if np.linalg.norm(end_a - end_b) <= shared_radius_m:
            mid = 0.5 * (times[:-1] + times[1:])
            near_a = np.linalg.norm(_positions_m(a, mid) - end_a, axis=1) <= shared_radius_m
            near_b = np.linalg.norm(_positions_m(b, mid) - end_b, axis=1) <= shared_radius_m
            keep = ~(near_a & near_b)
    if not keep.any():
        return None
    i = int(np.flatnonzero(keep)[np.argmin(dist[keep])])
    return float(dist[i]), float(t_min[i])


def check(view: PlanView) -> Finding:
    limits = view.scenario.limits
    tracks = view.tracks
    finding = Finding()
    # No pair compared (one UAV, or no common flying time): report the planning
    # space's diagonal, finite so that the result survives JSON; pair stays None.
    b = view.scenario.bounds
    min_sep = math.dist((1000.0 * b.x_km[0], 1000.0 * b.y_km[0], b.z_m[0]),
                        (1000.0 * b.x_km[1], 1000.0 * b.y_km[1], b.z_m[1]))
    pair: tuple[str, str] | None = None
    at: float | None = None
    # Pairs in the order of their lower bound (gcs_planner/pair_bounds.py); a pair
    # whose bound is at or above the limit and above the closest pair so far can
    # neither fail nor be the closest: it is not compared. Reasons and the closest
    # pair come out as if every pair had been compared in order (ties: the first).
    bounds = separation_lower_bounds([to_metres(np.asarray(t.points_km)) for t in tracks],
                                     [np.asarray(t.times_s, dtype=np.float64) for t in tracks])
    iu, ju = np.triu_indices(len(tracks), k=1)
    order = np.argsort(bounds[iu, ju], kind="stable")
    found_pairs: list[tuple[int, int, float, float]] = []
    best: tuple[float, int, int] | None = None
    for q in order:
        i, j, bound = int(iu[q]), int(ju[q]), float(bounds[iu[q], ju[q]])
        if bound == np.inf or (bound >= limits.min_separation_m and best is not None
                               and bound > best[0]):
            break  # sorted: every later pair is at least as far
        found = pair_separation(tracks[i], tracks[j], limits.shared_target_radius_m)
        if found is None:
            continue
        dist, t = found
        found_pairs.append((i, j, dist, t))
        if best is None or (dist, i, j) < best:
            best = (dist, i, j)
    for i, j, dist, t in sorted(found_pairs):
        if dist < limits.min_separation_m:
            finding.reasons.append(
                f"{tracks[i].uav_id} and {tracks[j].uav_id}: separation {dist:.1f} m at "
                f"t = {t:.1f} s is below the minimum {limits.min_separation_m:g} m")
    if best is not None:
        dist, i, j = best
        t = next(t for pi, pj, _, t in found_pairs if (pi, pj) == (i, j))
        if dist < min_sep:
            min_sep, pair, at = dist, (tracks[i].uav_id, tracks[j].uav_id), t
    finding.fleet.update(min_separation_m=min_sep, min_separation_pair=pair,
                         min_separation_at_s=at)
    return finding
