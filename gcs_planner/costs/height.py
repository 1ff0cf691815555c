"""Flying-height cost, eq. (7): |h_i - safth_i| over the waypoints, h_i above the terrain."""

from __future__ import annotations

import numpy as np

from gcs_planner.terrain import TerrainSurface


def height_above_terrain_m(terrain: TerrainSurface, points: np.ndarray) -> np.ndarray:
    """h = z - terrain(x, y) in m for points (..., 3) -> (...,)."""
    return points[..., 2] - terrain.height(points[..., 0], points[..., 1])


# Weight of the shortfall below the minimum clearance, relative to eq. (7)'s part.
FLOOR_WEIGHT = 10.0


def height_cost(height_m: np.ndarray, safe_height_m: np.ndarray, min_clearance_m: float = 0.0
                ) -> np.ndarray:
    """k3 * J_height: (mean over waypoints of |h_i - safth| + FLOOR_WEIGHT * sum over
    waypoints of max(0, min_clearance - h_i)) / safth.

    height_m (U, N, K) above the terrain at P1..PK; safe_height_m (U,) (> 0) -> (U, N).
    The second part makes flying below the minimum clearance far dearer than
    flying above the safe height (eq. 7 alone is symmetric); summed, not averaged,
    so that one low waypoint costs the same with 10 or 40 waypoints.
    """
    safe = safe_height_m[:, None, None]
    # add.reduce / count: the mean, without np.mean's wrapper overhead (hot loop).
    dev = np.add.reduce(np.abs(height_m - safe), axis=-1)
    dev /= height_m.shape[-1]
    dev += FLOOR_WEIGHT * np.add.reduce(np.maximum(min_clearance_m - height_m, 0.0), axis=-1)
    dev /= safe_height_m[:, None]
    return dev
