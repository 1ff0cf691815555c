"""Optional smoothing of a planned path into more, gentler waypoints, clearance re-verified.

The planner's paths are polylines with corners at P1..Pn; a plane cuts each corner
(ArduPlane turns early by its turn radius), a little differently from the polyline the
verification checked. `smooth_path` replaces the interior legs P1..Pn by a centripetal
Catmull-Rom spline through the same waypoints (no overshoot loops, it passes every
waypoint), sampled `points_per_leg` times per leg. The first leg (start -> P1: the
takeoff is built on it) and the last (Pn -> target: the acceptance radius is measured on
it) stay straight.

The result is re-verified before it is used: sampled every <= 50 m, it must stay
inside the bounds and keep at every sample at least the smaller of the UAV's safe
height and the clearance the original interior legs had there at their lowest. When
it does not, `SmoothingError` says where and by how much (`build_missions` then keeps
the original path and records that in `MissionSet.notes`).
"""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.scenario import UAV, Bounds
from gcs_planner.terrain import TerrainSurface
from gcs_planner.units import KM_KM_M_TO_M, points_m

CHECK_STEP_M = 50.0


class SmoothingError(ValueError):
    """A smoothed path that fails the clearance or bounds re-check."""


_to_m = points_m  # gcs_planner.units


def _catmull_rom(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray,
                 s: np.ndarray) -> np.ndarray:
    """Centripetal (alpha = 0.5) Catmull-Rom between p1 and p2 at fractions s (K,);
    points in metres (3,). Returns (K, 3)."""
    def knot(a: np.ndarray, b: np.ndarray) -> float:
        return max(float(np.linalg.norm(b - a)) ** 0.5, 1e-9)

    t0 = 0.0
    t1 = t0 + knot(p0, p1)
    t2 = t1 + knot(p1, p2)
    t3 = t2 + knot(p2, p3)
    t = (t1 + s * (t2 - t1))[:, None]
    a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1
    a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
    a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
    b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2
    b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
    return (t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2


def _samples(points_m: np.ndarray, step_m: float) -> np.ndarray:
    """(S, 3) points every <= step_m along a polyline in metres, vertices included."""
    out = [points_m[:1]]
    for a, b in zip(points_m[:-1], points_m[1:], strict=True):
        n = max(1, int(math.ceil(float(np.hypot(*(b[:2] - a[:2]))) / step_m)))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


def _clearance(terrain: TerrainSurface, pts_m: np.ndarray) -> np.ndarray:
    return pts_m[:, 2] - terrain.height(pts_m[:, 0] / 1000.0, pts_m[:, 1] / 1000.0)


def smooth_path(terrain: TerrainSurface, bounds: Bounds, uav: UAV,
                path_km: np.ndarray, *, points_per_leg: int = 4) -> np.ndarray:
    """The smoothed path (M, 3) local `[x_km, y_km, z_m]`, start and target unchanged.

    path_km: (N, 3) [start, P1..Pn, target]. With fewer than two interior waypoints
    there is no interior leg and the path is returned unchanged.
    Raises SmoothingError when the re-check fails (module docstring).
    """
    pts = np.asarray(path_km, dtype=np.float64)
    if points_per_leg < 1:
        raise ValueError(f"points_per_leg must be >= 1, got {points_per_leg}")
    n = pts.shape[0]
    if n < 4 or points_per_leg == 1:
        return pts.copy()
    m = _to_m(pts)
    s = np.arange(points_per_leg) / points_per_leg
    pieces = [m[:2]]  # start, P1
    for i in range(1, n - 2):  # legs P_i -> P_{i+1}, i = 1 .. n-3
        seg = _catmull_rom(m[i - 1], m[i], m[i + 1], m[i + 2], s)
        pieces.append(seg[1:])  # s = 0 is P_i, already there
        pieces.append(m[i + 1][None, :])
    pieces.append(m[-1:])  # target
    new_m = np.vstack(pieces)

    interior_old = _samples(m[1:-1], CHECK_STEP_M)
    interior_new = _samples(new_m[1:-1], CHECK_STEP_M)
    need = min(uav.safe_height_m, float(_clearance(terrain, interior_old).min()))
    clear = _clearance(terrain, interior_new)
    worst = int(np.argmin(clear))
    if clear[worst] < need - 1e-6:
        p = interior_new[worst]
        raise SmoothingError(
            f"{uav.id}: the smoothed path clears the terrain by {clear[worst]:.1f} m at "
            f"[{p[0] / 1000:.3f}, {p[1] / 1000:.3f}, {p[2]:.1f}], needs {need:.1f} m")
    out = new_m.copy()
    out[:, :2] /= 1000.0
    inside = [bounds.contains(tuple(p)) for p in _samples(new_m, CHECK_STEP_M) / KM_KM_M_TO_M]
    if not all(inside):
        raise SmoothingError(f"{uav.id}: the smoothed path leaves the bounds")
    return out
