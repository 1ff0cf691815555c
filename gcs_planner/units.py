"""Units of the local frame: `[x_km, y_km, z_m]` points, and their conversion to metres."""

from __future__ import annotations

import numpy as np

M_PER_KM = 1000.0
# multiply a `[x_km, y_km, z_m]` point (or an (..., 3) array of them) by this: metres
KM_KM_M_TO_M = np.array([M_PER_KM, M_PER_KM, 1.0])


def points_m(points_km: np.ndarray) -> np.ndarray:
    """(..., 3) `[x_km, y_km, z_m]` -> a new (..., 3) float64 array in metres."""
    out = np.array(points_km, dtype=np.float64)
    out[..., :2] *= M_PER_KM
    return out
