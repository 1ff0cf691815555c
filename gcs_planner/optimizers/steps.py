"""The grey wolf steps every GWO variant shares, eq. (13)-(19): the convergence factor,
the move of the wolves towards their leaders, and the leader update (the three best
candidates of each pack)."""

from __future__ import annotations

import numpy as np

from gcs_planner.objective import PathCosts

A_START = 2.0  # eq. (16): "a reduces from 2 to 0 gradually" (linearly, as in GWO)


def convergence_factor(iteration: int, iterations: int) -> float:
    """a of eq. (16) at iteration 0..T-1: linear from 2 towards 0."""
    return A_START * (1.0 - iteration / iterations)


def gwo_step(x: np.ndarray, leaders: np.ndarray, a: float, rng: np.random.Generator
             ) -> np.ndarray:
    """Eq. (17)-(19): new positions (U, N, D) of wolves x (U, N, D) led by
    leaders (U, 3, D) (alpha, beta, delta of each pack)."""
    u, n, d = x.shape
    r = rng.random((2, 3, u, n, d))
    lead = leaders.transpose(1, 0, 2)[:, :, None, :]  # (3, U, 1, D)
    # Eq. (14)-(19) regrouped (the same values up to rounding): with A = a (2 r0 - 1)
    # and C = 2 r1, the mean of L - A |C L - x| over the three leaders is
    # mean(L) - (2 a / 3) sum (r0 - 1/2) |2 r1 L - x|, computed in place on the
    # draws: the fixed cost of numpy calls is what the hot loop pays.
    dist = np.multiply(r[1], 2.0 * lead, out=r[1])  # C L
    dist -= x
    np.abs(dist, out=dist)  # eq. (17)
    half = np.subtract(r[0], 0.5, out=r[0])
    half *= dist
    spread = np.add.reduce(half, axis=0)
    spread *= -2.0 * a / 3.0
    spread += np.add.reduce(lead, axis=0) / 3.0
    return spread


def select_leaders(x: np.ndarray, costs: PathCosts, j: np.ndarray
                   ) -> tuple[np.ndarray, PathCosts, np.ndarray]:
    """The three best of each pack: x (U, M, D), costs (U, M), J (U, M) ->
    (U, 3, D), PathCosts (U, 3), J (U, 3); ties keep the earlier candidate."""
    order = j.argsort(axis=1, kind="stable")[:, :3]  # the method: no np.argsort wrapper
    rows = np.arange(j.shape[0])[:, None]
    return x[rows, order], costs.take(order), j[rows, order]


