"""Geometry shared by the checks: sampling a track, metres, formatting a point."""

from __future__ import annotations

import numpy as np

from gcs_planner.units import points_m

SAMPLE_SPACING_M = 100.0  # the verification samples the flown polyline every <= 100 m


to_metres = points_m  # (M, 3) `[x_km, y_km, z_m]` -> metres (gcs_planner.units)


def sample_track(points_km: np.ndarray, spacing_m: float = SAMPLE_SPACING_M
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Points every <= spacing_m along a polyline (M, 3): (samples (S, 3) in
    `[x_km, y_km, z_m]`, position (S,) = segment index + fraction along it)."""
    pts = np.asarray(points_km, dtype=np.float64)
    if len(pts) == 1:
        return pts.copy(), np.zeros(1)
    seg_m = np.linalg.norm(np.diff(to_metres(pts), axis=0), axis=1)
    pieces = np.maximum(np.ceil(seg_m / spacing_m).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(seg_m)), pieces)
    first = np.cumsum(pieces) - pieces
    frac = (np.arange(pieces.sum()) - np.repeat(first, pieces)) / np.repeat(pieces, pieces)
    d = np.diff(pts, axis=0)
    samples = pts[seg] + frac[:, None] * d[seg]
    samples = np.vstack([samples, pts[-1]])
    position = np.concatenate([seg + frac, [len(seg_m)]])
    return samples, position


def fmt_point(p: np.ndarray) -> str:
    return f"[{p[0]:.3f} km, {p[1]:.3f} km, {p[2]:.1f} m]"


def positions_m(points_km: np.ndarray, times_s: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Where a UAV flying points_km (M, 3) at times_s (M,) is at times at_s (T,): (T, 3) m."""
    pts = to_metres(np.asarray(points_km))
    t = np.asarray(times_s, dtype=np.float64)
    return np.stack([np.interp(at_s, t, pts[:, i]) for i in range(3)], axis=1)


def max_speed_mps(points_km: np.ndarray, times_s: np.ndarray) -> float:
    """The fastest segment of a timed polyline (m/s; 0 for a point)."""
    pts = to_metres(np.asarray(points_km))
    if len(pts) < 2:
        return 0.0
    dist = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    dt = np.diff(np.asarray(times_s, dtype=np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.where(dt > 0.0, dist / dt, 0.0)
    return float(speed.max())
