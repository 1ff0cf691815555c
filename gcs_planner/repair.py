"""The deterministic repair pass after the optimizer (docs/model.md "Repair").

The objective scores clearance at the waypoints and the threat at m samples a
segment; the verification samples every <= 100 m. A plan can therefore miss the
minimum clearance between two waypoints by a metre, or keep a corner a little
tighter than the bank limit allows: failures a small, local change removes. Per
UAV, in this order:

1. Turns: a vertex whose turn needs more room than its legs give (at vmax, the
   objective's radius) moves towards the midpoint of its neighbours, just far
   enough (bisection), keeping its height above the terrain.
2. Clearance: every cruise segment (P1 on; the first leg is the takeoff's) is
   sampled as the verification samples it; a segment whose lowest sample is below
   the minimum clearance (plus LIFT_MARGIN_M) lifts its waypoints by the shortfall
   (the last one, before the fixed target, by the shortfall over its share).
3. Climb/dive: the lifts are propagated so that no cruise segment climbs or dives
   beyond its limit (lifting only: the smallest such lift, two passes), clipped to
   the bounds. Steps 2-3 repeat until nothing is short (at most LIFT_ROUNDS).
4. Time (`pad_paths`, only where holds are not allowed or limited): a UAV that would
   still arrive before T* at vmin after its longest hold is given a longer path, the
   smallest smooth bulge aside that makes it long enough, then steps 1-3 again.

Pure numpy on the path: the same path gives the same repair.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from gcs_planner.scenario import Scenario
from gcs_planner.terrain import TerrainCoverageError, TerrainSurface, terrain_for
from gcs_planner.turns import corner_tangents, need_ratio, turn_radius_m
from gcs_planner.units import KM_KM_M_TO_M
from gcs_planner.verification import SAMPLE_SPACING_M

# Clearance the lift aims above the minimum: the export rounds positions to 1e-7 deg
# (~1 cm) and re-samples terrain-following legs; a metre covers both.
LIFT_MARGIN_M = 1.0
LIFT_ROUNDS = 8
# A repaired turn uses at most this share of the room its legs give (the objective
# scores turns free up to 0.9; the verification allows 1).
TURN_TARGET = 0.95
TURN_BISECTIONS = 12
TURN_SWEEPS = 3
# Climb/dive limits are kept with this share of margin (the export's rounding).
ANGLE_MARGIN = 0.995
# The widest detour a UAV that may not hold is given to lose time: a bulge of
# amplitude up to this share of its start->target distance (a path ~1.46 x as long).
MAX_BULGE_FRACTION = 0.5


def _legs(pts_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.diff(pts_m[:, :2], axis=0)
    return d[:, 0], d[:, 1], np.hypot(d[:, 0], d[:, 1])


def _needs(pts_km: np.ndarray, radius_m: float) -> np.ndarray:
    """Need ratio of the interior vertices 1..M-2 of a path (M, 3) km."""
    pts_m = pts_km * KM_KM_M_TO_M
    dx, dy, g = _legs(pts_m)
    tan_half, half = corner_tangents(dx, dy, g)
    return need_ratio(tan_half, half, radius_m)


def _need_if_moved(pts: np.ndarray, k: int, lam: float, radius_m: float) -> float:
    """The worst need ratio of vertices k-1..k+1 with vertex k moved the share lam of
    the way to its neighbours' midpoint."""
    trial = pts.copy()
    mid = 0.5 * (pts[k - 1, :2] + pts[k + 1, :2])
    trial[k, :2] = pts[k, :2] + lam * (mid - pts[k, :2])
    return float(_needs(trial, radius_m)[max(k - 2, 0):min(k + 1, len(pts) - 2)].max())


def smooth_turns(pts_km: np.ndarray, radius_m: float, terrain: TerrainSurface
                 ) -> tuple[np.ndarray, list[int]]:
    """Step 1 on one path (M, 3): the path and the vertices moved."""
    pts = pts_km.copy()
    moved: set[int] = set()
    if radius_m <= 0.0 or len(pts) < 3:
        return pts, []
    for _ in range(TURN_SWEEPS):
        order = np.argsort(-_needs(pts, radius_m), kind="stable") + 1
        for k in (int(j) for j in order):
            now = float(_needs(pts, radius_m)[k - 1])
            if now <= TURN_TARGET:
                continue
            full = _need_if_moved(pts, k, 1.0, radius_m)
            if full > TURN_TARGET and full >= now:
                continue  # the neighbours' own turns are the problem
            lo, hi = 0.0, 1.0
            for _ in range(TURN_BISECTIONS):
                lam = 0.5 * (lo + hi)
                if _need_if_moved(pts, k, lam, radius_m) <= TURN_TARGET:
                    hi = lam
                else:
                    lo = lam
            agl = pts[k, 2] - float(terrain.height(pts[k, 0], pts[k, 1]))
            mid = 0.5 * (pts[k - 1, :2] + pts[k + 1, :2])
            pts[k, :2] = pts[k, :2] + hi * (mid - pts[k, :2])
            pts[k, 2] = float(terrain.height(pts[k, 0], pts[k, 1])) + agl
            moved.add(k)
        if _needs(pts, radius_m).max() <= TURN_TARGET:
            break
    return pts, sorted(moved)


def _clearance_lift(pts: np.ndarray, terrain: TerrainSurface, floor_m: float) -> np.ndarray:
    """Step 2: how much to lift each vertex (M,) so that every cruise segment's
    samples clear floor_m (vertex 0, the start, and the target are fixed)."""
    m = len(pts)
    lift = np.zeros(m)
    for k in range(1, m - 1):
        a, b = pts[k], pts[k + 1]
        ground_m = 1000.0 * float(np.hypot(*(b[:2] - a[:2])))
        n = max(int(math.ceil(math.hypot(ground_m, b[2] - a[2]) / SAMPLE_SPACING_M)), 1)
        f = np.arange(n + 1) / n
        xy = a[:2] + f[:, None] * (b[:2] - a[:2])
        z = a[2] + f * (b[2] - a[2])
        short = floor_m - (z - terrain.height(xy[:, 0], xy[:, 1]))
        if short.max() <= 0.0:
            continue
        if k + 1 == m - 1:  # the target is fixed: lifting P_k raises sample f by (1 - f)
            share = 1.0 - f
            ok = share > 1e-6
            need = float(np.max(np.where(ok, short / np.where(ok, share, 1.0), 0.0)))
            lift[k] = max(lift[k], need)
        else:
            lift[k] = max(lift[k], float(short.max()))
            lift[k + 1] = max(lift[k + 1], float(short.max()))
    return lift


def _angle_envelope(pts: np.ndarray, climb_rad: float, dive_rad: float) -> np.ndarray:
    """Step 3: the smallest z >= pts' z (M,) keeping the cruise segments (1..M-2)
    within the climb and dive limits, start and target fixed."""
    z = pts[:, 2].copy()
    g = 1000.0 * np.hypot(*np.diff(pts[:, :2], axis=0).T)
    up, down = math.tan(climb_rad) * ANGLE_MARGIN, math.tan(dive_rad) * ANGLE_MARGIN
    m = len(z)
    for _ in range(2):
        for k in range(m - 2, 0, -1):  # a climb into k+1 lifts k
            z[k] = max(z[k], z[k + 1] - up * g[k])
        for k in range(1, m - 2):  # a dive from k lifts k+1
            z[k + 1] = max(z[k + 1], z[k] - down * g[k])
    return z


def repair_path(scenario: Scenario, terrain: TerrainSurface, pts_km: np.ndarray,
                radius_m: float) -> tuple[np.ndarray, list[str]]:
    """The repaired path (M, 3) and what was changed, one line a step."""
    limits = scenario.limits
    pts, moved = smooth_turns(np.asarray(pts_km, dtype=np.float64), radius_m, terrain)
    notes = []
    if moved:
        notes.append(f"smoothed the turns at waypoints {', '.join(f'P{k}' for k in moved)}")
    floor = limits.min_clearance_m + LIFT_MARGIN_M
    before = pts[:, 2].copy()
    z_hi = scenario.bounds.z_m[1]
    for _ in range(LIFT_ROUNDS):
        lift = _clearance_lift(pts, terrain, floor)
        if not lift.any():
            break
        pts[:, 2] += lift
        pts[1:-1, 2] = np.minimum(_angle_envelope(pts, math.radians(limits.max_climb_deg),
                                                  math.radians(limits.max_dive_deg))[1:-1],
                                  z_hi)
    raised = pts[:, 2] - before
    if np.any(raised > 1e-9):
        k = int(np.argmax(raised))
        notes.append(f"lifted {int(np.sum(raised > 1e-9))} waypoint(s) for clearance, "
                     f"at most {raised[k]:.1f} m (P{k})")
    return pts, notes


def _length_m(pts: np.ndarray) -> float:
    d = np.diff(pts, axis=0)
    return float(np.sqrt((1000.0 * d[:, 0]) ** 2 + (1000.0 * d[:, 1]) ** 2 + d[:, 2] ** 2).sum())


def _bulged(pts: np.ndarray, amplitude_km: float, terrain: TerrainSurface) -> np.ndarray:
    """The path with its interior waypoints pushed amplitude_km * sin(pi s) to the left
    of the start->target line (s their fraction along it), heights above the
    terrain kept."""
    out = pts.copy()
    d = pts[-1, :2] - pts[0, :2]
    normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    along = (pts[1:-1, :2] - pts[0, :2]) @ d / float(d @ d)
    agl = pts[1:-1, 2] - terrain.height(pts[1:-1, 0], pts[1:-1, 1])
    out[1:-1, :2] += amplitude_km * np.sin(np.pi * np.clip(along, 0.0, 1.0))[:, None] * normal
    out[1:-1, 2] = terrain.height(out[1:-1, 0], out[1:-1, 1]) + agl
    return out


def lengthen_path(scenario: Scenario, terrain: TerrainSurface, pts_km: np.ndarray,
                  want_m: float, radius_m: float) -> tuple[np.ndarray, list[str]]:
    """A UAV that may not hold long enough to meet T*: its path lengthened to want_m by
    the smallest smooth bulge aside (left first, then right; up to MAX_BULGE_FRACTION
    of its distance, inside the bounds), then step 1-3 repairs. Unchanged if none
    reaches it."""
    pts = np.asarray(pts_km, dtype=np.float64)
    have = _length_m(pts)
    if have >= want_m or len(pts) < 3:
        return pts, []
    reach_km = MAX_BULGE_FRACTION * float(np.hypot(*(pts[-1, :2] - pts[0, :2])))
    b = scenario.bounds
    for side in (1.0, -1.0):
        top = _bulged(pts, side * reach_km, terrain)
        inside = (np.all(top[:, 0] >= b.x_km[0]) and np.all(top[:, 0] <= b.x_km[1])
                  and np.all(top[:, 1] >= b.y_km[0]) and np.all(top[:, 1] <= b.y_km[1]))
        if not inside or _length_m(top) < want_m:
            continue
        lo, hi = 0.0, reach_km
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if _length_m(_bulged(pts, side * mid, terrain)) >= want_m:
                hi = mid
            else:
                lo = mid
        fixed, notes = repair_path(scenario, terrain, _bulged(pts, side * hi, terrain), radius_m)
        return fixed, [f"lengthened by {(_length_m(fixed) - have) / 1000:.1f} km (a "
                       f"{hi:.1f} km bulge to the {'left' if side > 0 else 'right'}) to meet "
                       "T* without the hold it may not fly", *notes]
    return pts, []


def longest_detour_m(start: np.ndarray, target: np.ndarray, waypoints: int) -> float:
    """The length (m) of the widest bulge `lengthen_path` gives a straight path of
    `waypoints` stations from start to target (3-D points, z interpolated)."""
    f = np.arange(waypoints + 2) / (waypoints + 1)
    pts = start + f[:, None] * (target - start)
    d = pts[-1, :2] - pts[0, :2]
    normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    pts[1:-1, :2] += (MAX_BULGE_FRACTION * float(np.hypot(*d))
                      * np.sin(np.pi * f[1:-1])[:, None] * normal)
    return _length_m(pts)


def _fix_each_uav(scenario: Scenario, paths_km: np.ndarray, vmax_mps: np.ndarray,
                  terrain: TerrainSurface | None,
                  fix: Callable[[int, TerrainSurface, np.ndarray, float],
                                tuple[np.ndarray, list[str]]]
                  ) -> tuple[np.ndarray, list[str]]:
    """fix(i, terrain, path (M, 3), turn radius at vmax) on every UAV's path: (paths,
    notes naming the UAVs). A path that leaves a DEM's coverage is left as it is, to
    the verification, which names the point."""
    terrain = terrain_for(scenario) if terrain is None else terrain
    radius = np.array([float(turn_radius_m(v, bank)) for v, bank in
                       zip(vmax_mps, scenario.bank_limits_deg(), strict=True)])
    out = np.array(paths_km, dtype=np.float64)
    notes = []
    for i, uav in enumerate(scenario.fleet):
        try:
            fixed, why = fix(i, terrain, out[i], float(radius[i]))
        except TerrainCoverageError:
            continue
        out[i] = fixed
        notes.extend(f"{uav.id}: {n}" for n in why)
    return out, notes


def pad_paths(scenario: Scenario, paths_km: np.ndarray, want_m: np.ndarray,
              vmax_mps: np.ndarray, terrain: TerrainSurface | None = None
              ) -> tuple[np.ndarray, list[str]]:
    """`lengthen_path` for every UAV whose want_m (U,) exceeds its length."""
    return _fix_each_uav(scenario, paths_km, vmax_mps, terrain,
                         lambda i, t, path, radius: lengthen_path(
                             scenario, t, path, float(want_m[i]), radius))


def repair_paths(scenario: Scenario, paths_km: np.ndarray, vmax_mps: np.ndarray,
                 terrain: TerrainSurface | None = None) -> tuple[np.ndarray, list[str]]:
    """Repair every UAV's path, paths_km (U, M, 3): (paths, notes naming the UAVs).
    terrain: the scenario's (terrain_for) if the caller has it. A path that leaves a
    DEM's coverage is left to the verification, which names the point."""
    return _fix_each_uav(scenario, paths_km, vmax_mps, terrain,
                         lambda i, t, path, radius: repair_path(scenario, t, path, radius))
