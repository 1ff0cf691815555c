"""GWO: the original grey wolf optimizer of sec. 3.1 (eq. 13-19), one pack on the whole
fleet as one problem: every wolf is a complete fleet plan (all UAVs' decision
vectors), its fitness the fleet cost (the sum of its UAVs' J with the cooperation term
among them). The paper's GWO baseline of sec. 4.2, the "relatively small" algorithm
that sec. 3.2.1 improves on with one sub-population per UAV (`mp_gwo.MPGWO`).
`cgwo.CGWO` is Algorithm 1: this pack with the chaotic parts switched on.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.objective import PathCosts
from gcs_planner.optimizers.base import FleetOptimizer, OptimizerResult, Progress, report
from gcs_planner.optimizers.chaos import (
    CLS_POINTS,
    chaotic_candidates,
    chaotic_population,
    cls_radius,
    logistic_map,
    seed_state,
    uniform_from_chaos,
)
from gcs_planner.optimizers.steps import convergence_factor, gwo_step


class GWO(FleetOptimizer):
    """The original GWO, one pack of whole-fleet wolves; `CGWO` adds the chaos."""

    chaotic = False

    def fleet_cost(self, costs: PathCosts) -> tuple[np.ndarray, np.ndarray]:
        """(J (U, N), fleet cost (N,)) with column n of costs one fleet."""
        j = self.objective.total(costs, self.objective.coop(costs))
        return j, j.sum(axis=0)

    def run(self, progress: Progress | None = None) -> OptimizerResult:
        u, _, d = self.lower.shape
        n = self.population
        if self.chaotic:
            x = chaotic_population(self.rng, self.lower, self.span, 2 * n)  # 2N fleets
        else:
            x = self.uniform(n)  # (U, N, D): N fleets
        costs = self.evaluate(x)
        j, fit = self.fleet_cost(costs)
        # Chaotic: the best N of the 2N; otherwise the N fleets as drawn.
        keep = np.argsort(fit, kind="stable")[:n] if self.chaotic else np.arange(n)
        x, costs, fit = x[:, keep], costs.take(np.broadcast_to(keep, (u, n))), fit[keep]
        order = np.argsort(fit, kind="stable")[:3]
        leaders_x, leaders = x[:, order], costs.take(np.broadcast_to(order, (u, 3)))
        leaders_fit = fit[order]
        # Per-UAV J of the leader fleets (each fleet's coop is among its own UAVs, so
        # a fleet's J does not change while it stays a leader).
        leaders_j = j[:, keep][:, order]
        z = seed_state(self.rng, (u, CLS_POINTS, d)) if self.chaotic else None
        convergence = []
        for t in range(self.iterations):
            x = gwo_step(x, leaders_x, convergence_factor(t, self.iterations), self.rng)
            costs = self.evaluate(x)
            j, fit = self.fleet_cost(costs)
            pool_x = np.concatenate([leaders_x, x], axis=1)
            pool = leaders.join(costs)
            pool_fit = np.concatenate([leaders_fit, fit])
            order = np.argsort(pool_fit, kind="stable")[:3]
            leaders_x = pool_x[:, order]
            leaders = pool.take(np.broadcast_to(order, (u, 3)))
            leaders_fit = pool_fit[order]
            leaders_j = np.concatenate([leaders_j, j], axis=1)[:, order]
            if z is not None:
                # Chaotic local search around the alpha fleet, eq. (21).
                radius = cls_radius(t, self.iterations) * self.local_scale
                cand_x = chaotic_candidates(leaders_x[:, :1, :], uniform_from_chaos(z), radius)
                z = logistic_map(z)
                cand = self.evaluate(cand_x)
                cand_j, cand_fit = self.fleet_cost(cand)
                best = int(np.argmin(cand_fit))
                if cand_fit[best] < leaders_fit[0]:
                    pool_x = np.concatenate([cand_x[:, best:best + 1], leaders_x[:, :2]], axis=1)
                    pool = cand.take(np.full((u, 1), best)).join(
                        leaders.take(np.broadcast_to(np.arange(2), (u, 2))))
                    leaders_x, leaders = pool_x, pool
                    leaders_fit = np.concatenate([[cand_fit[best]], leaders_fit[:2]])
                    leaders_j = np.concatenate([cand_j[:, best:best + 1], leaders_j[:, :2]], axis=1)
            # The alpha fleet's J as scored when it was found (no re-evaluation).
            convergence.append(leaders_j[:, 0].copy())
            report(progress, t + 1, self.iterations)
        alpha = leaders.take(np.zeros((u, 1), dtype=np.intp))
        return self.result(leaders_x[:, 0, :], alpha, convergence)
