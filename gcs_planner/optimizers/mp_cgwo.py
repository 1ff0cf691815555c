"""MP-CGWO (Algorithm 2): one chaotic GWO pack per UAV, stepped in lock-step.

Over `MPGWO` it adds sec. 3.2.2's two chaotic parts:
1) chaotic initialisation: 2N logistic-map points per pack mapped onto the bounds,
   the best N kept (mapped through the tent-map conjugacy, chaos.uniform_from_chaos,
   so that they spread uniformly over the bounds instead of piling up at them);
2) chaotic local search around each pack's alpha, eq. (21): X_c = X_alpha + R (z - 0.5)
   with z the logistic sequence (mapped the same way), R adapting to the pack's
   progress and so shrinking over the iterations; X_c replaces the alpha when it is
   better (greedy replacement).
"""

from __future__ import annotations

import numpy as np

from gcs_planner.objective import FleetObjective, PathCosts
from gcs_planner.optimizers.chaos import (
    CLS_POINTS,
    CLS_RADIUS_START,
    adapt_radius,
    chaotic_population,
    logistic_map,
    seed_state,
    uniform_from_chaos,
)
from gcs_planner.optimizers.mp_gwo import MPGWO

__all__ = ["CLS_POINTS", "MPCGWO"]

class MPCGWO(MPGWO):
    chaotic = True

    def __init__(self, objective: FleetObjective, population: int, iterations: int,
                 rng: np.random.Generator) -> None:
        super().__init__(objective, population, iterations, rng)
        u, _, d = self.lower.shape
        self.z = seed_state(rng, (u, CLS_POINTS, d))
        self.radius = np.full(u, CLS_RADIUS_START)
        self.last_alpha: np.ndarray | None = None

    def initial_population(self) -> tuple[np.ndarray, PathCosts]:
        x = chaotic_population(self.rng, self.lower, self.span, 2 * self.population)
        costs = self.evaluate(x)
        first = np.argmin(costs.base, axis=1)[:, None]
        j = self.score(costs, costs.take(first))
        keep = np.argsort(j, axis=1, kind="stable")[:, : self.population]
        return x[np.arange(x.shape[0])[:, None], keep], costs.take(keep)

    def search_points(self, iteration: int, alpha_x: np.ndarray) -> np.ndarray:
        """Chaotic local search, eq. (21), around each alpha (U, 1, D): (U, C, D).

        Evaluated in the same batch as the next wolves (one evaluation per
        iteration); the points then compete with the alpha of that step."""
        if self.last_alpha is not None:
            improved = (alpha_x[:, 0] != self.last_alpha).any(axis=1)
            self.radius = adapt_radius(self.radius, improved)
        self.last_alpha = alpha_x[:, 0].copy()
        radius = self.radius[:, None, None] * self.local_scale
        # Eq. (21) in place on the mapped chaos (the values of chaotic_candidates).
        cand = uniform_from_chaos(self.z)
        cand -= 0.5
        cand *= radius
        cand += alpha_x
        self.z = logistic_map(self.z)
        return cand
