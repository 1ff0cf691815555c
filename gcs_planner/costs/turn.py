"""Turn cost: corners tighter than the vehicle can fly (not a term of the paper).

Eq. (6) bounds the vertical manoeuvre (climb/dive angle); nothing in the paper
bounds the horizontal one, and a path whose corners need a tighter circle than the
bank limit allows is not flown as planned (the aircraft overshoots, or cuts the
corner and arrives early). Per vertex, the need ratio q = R_min tan(theta / 2) /
(half the shorter neighbouring leg) (`gcs_planner.turns`) is <= 1 when the turn
fits; the term is

    k6 J_turn = EXCESS_WEIGHT * sum over vertices of max(0, q - FREE_RATIO)

0 for every path whose turns fit with a margin, so a flyable path costs exactly
what eq. (4) gives it. It enters J with the angle weight w2 (eq. 4's weights stay
as printed and still sum to 1): the limits of a manoeuvre share one weight.
docs/model.md "Turns".
"""

from __future__ import annotations

import numpy as np

# Turns using up to this share of the tangent length their legs allow are free:
# the margin left for the speed actually flown (<= vmax) and the export's rounding.
FREE_RATIO = 0.9
# A turn needing twice the room it has costs as much as ~1.1 of fuel (a path 10 x
# longer): more than any detour that avoids it.
EXCESS_WEIGHT = 10.0


def turn_cost(dx_m: np.ndarray, dy_m: np.ndarray, ground_m: np.ndarray,
              radius_m: np.ndarray) -> np.ndarray:
    """k6 * J_turn of paths given by their legs dx_m, dy_m, ground_m (U, N, S) (m),
    radius_m (U,) the tightest radius each UAV turns on: (U, N).

    q = R tan(theta/2) / (min(legs) / 2) with tan(theta/2) = |a x b| / (|a| |b| + a.b)
    (gcs_planner.turns.corner_tangents), written out for the hot loop: the encoding's
    legs all advance along the start->target line, so no corner is a reversal and the
    denominator is > 0 (guarded for zero-length legs, whose cross product is 0).
    """
    ax, ay, bx, by = dx_m[..., :-1], dy_m[..., :-1], dx_m[..., 1:], dy_m[..., 1:]
    la, lb = ground_m[..., :-1], ground_m[..., 1:]
    q = ax * by
    q -= ay * bx
    np.abs(q, out=q)
    q *= (2.0 * radius_m)[:, None, None]
    denom = ax * bx
    denom += ay * by
    denom += la * lb
    denom *= np.minimum(la, lb)
    np.maximum(denom, 1e-300, out=denom)
    q /= denom
    q -= FREE_RATIO
    np.maximum(q, 0.0, out=q)
    out = np.add.reduce(q, axis=-1)
    out *= EXCESS_WEIGHT
    return out
