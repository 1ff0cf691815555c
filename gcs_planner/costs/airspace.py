"""Airspace cost: no-fly and threat zones as a hard constraint the optimizer sees.

Not one of eq. (4)'s terms (the paper has no airspace): added to J unweighted, so that
no choice of w1..w5 turns it off. Per sample the zones' penetration
(`Airspace.penetration_km`: how far the sample would have to move to be clear of the
zone and its margin, sideways or vertically), integrated along the path like the
threat term (each sample weighs its segment's ground length / m, normalised by
d_Tmin^2), times ZONE_WEIGHT: a path through a 2 km zone costs ~100, far above any
detour.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.airspace import Airspace

# Relative to the threat term's scale: as the other hard parts (eq. 6 and 7's excess).
ZONE_WEIGHT = 10.0


def airspace_cost(airspace: Airspace, x_km: np.ndarray, y_km: np.ndarray, z_m: np.ndarray,
                  ds_norm: np.ndarray, rows: int, samples_per_segment: int) -> np.ndarray:
    """ZONE_WEIGHT * sum of penetration * ds per path.

    x_km, y_km, z_m: (R * S,) samples of R = rows paths, m = samples_per_segment per
    segment; ds_norm (R * S / m,): the segments' ground length / m / d_Tmin^2. -> (R,).
    """
    pen = airspace.penetration_km(x_km, y_km, z_m)
    per_segment = np.add.reduce(pen.reshape(-1, samples_per_segment), axis=1)
    per_segment *= ds_norm
    return ZONE_WEIGHT * np.add.reduce(per_segment.reshape(rows, -1), axis=1)
