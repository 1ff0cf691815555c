"""MP-GWO: grey wolf optimizer, eq. (13)-(19), one sub-population per UAV in lock-step.

Each UAV's pack keeps its three best paths found so far (alpha, beta, delta); every
wolf moves to the mean of the three points eq. (18) draws around them. The packs
step together: all wolves are scored with the cooperation term against the other
UAVs' alphas of the previous step, then all leaders are updated at once. MP-CGWO
without its chaotic parts (`mp_cgwo.MPCGWO`): the ablation "mp-gwo".
"""

from __future__ import annotations

import numpy as np

from gcs_planner.objective import PathCosts
from gcs_planner.optimizers.base import FleetOptimizer, OptimizerResult, Progress, report
from gcs_planner.optimizers.steps import convergence_factor, gwo_step, select_leaders


class MPGWO(FleetOptimizer):
    """Multi-population GWO; `MPCGWO` adds chaotic initialisation and local search."""

    chaotic = False

    def initial_population(self) -> tuple[np.ndarray, PathCosts]:
        x = self.uniform(self.population)
        return x, self.evaluate(x)

    def search_points(self, iteration: int, alpha_x: np.ndarray) -> np.ndarray | None:
        """Extra candidates (U, C, D) tried against each alpha (U, 1, D); GWO: none."""
        return None

    def run(self, progress: Progress | None = None) -> OptimizerResult:
        x, costs = self.initial_population()
        u, n = x.shape[:2]
        zero = np.zeros((u, 1), dtype=np.intp)
        rows = np.arange(u)
        # No alphas yet: rank by the per-path terms to pick provisional ones.
        first = np.argmin(costs.base, axis=1)[:, None]
        leaders_x, leaders, _ = select_leaders(x, costs, self.score(costs, costs.take(first)))
        alpha = leaders.take(zero)
        convergence = []
        for t in range(self.iterations):
            x = gwo_step(x, leaders_x, convergence_factor(t, self.iterations), self.rng)
            extra = self.search_points(t, leaders_x[:, :1, :])
            batch = x if extra is None else np.concatenate([x, extra], axis=1)
            costs = self.evaluate(batch)  # one call for the wolves and the local search
            pool_x = np.concatenate([leaders_x, batch], axis=1)
            pool = leaders.join(costs)
            j = self.score(pool, alpha)  # all against the alphas of the previous step
            m = 3 + n
            leaders_x, leaders, j_lead = select_leaders(pool_x[:, :m], pool.columns(0, m),
                                                        j[:, :m])
            if extra is not None:
                # Greedy replacement of the alpha (sec. 3.2.2): the best chaotic point
                # replaces the alpha if it beats it.
                best = j[:, m:].argmin(axis=1)
                best += m
                j_best = j[rows, best]
                better = j_best < j_lead[:, 0]
                if better.any():
                    # The leaders' arrays are select_leaders' own copies: written in place.
                    won, at = rows[better], best[better]
                    j_lead[won, 0] = j_best[better]
                    leaders_x[better, 0] = pool_x[won, at]
                    leaders.terms[:, won, 0] = pool.terms[:, won, at]
                    leaders.track[:, won, 0] = pool.track[:, won, at]
                    leaders.near_end[won, 0] = pool.near_end[won, at]
            # Views, no copies: these leaders' arrays are never written again (the
            # next step's select_leaders makes new ones).
            alpha = leaders.columns(0, 1)
            # Each alpha's J as scored this step (against the previous alphas).
            convergence.append(j_lead[:, 0].copy())
            report(progress, t + 1, self.iterations)
        return self.result(leaders_x[:, 0, :], alpha, convergence)
