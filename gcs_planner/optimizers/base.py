"""What every fleet optimizer shares: counting evaluations, scoring against the
other UAVs' best paths (the lock-step co-evolution,
docs/model.md "Optimizers"), the run's result."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs_planner.objective import FleetObjective, PathCosts

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class OptimizerResult:
    """best_x (U, D): the plan; costs: its PathCosts (U, 1); coop, cost: (U,) its
    cooperation term and J; convergence (T, U): each UAV's best J after each
    iteration; fleet_convergence (T,): their sum; evaluations: paths evaluated."""

    best_x: np.ndarray
    costs: PathCosts
    coop: np.ndarray
    cost: np.ndarray
    convergence: np.ndarray
    fleet_convergence: np.ndarray
    evaluations: int


class FleetOptimizer:
    """State shared by the optimizers: the objective, the rng, the evaluation count."""

    def __init__(self, objective: FleetObjective, population: int, iterations: int,
                 rng: np.random.Generator) -> None:
        self.objective = objective
        self.population = population
        self.iterations = iterations
        self.rng = rng
        self.evaluations = 0
        self.lower = objective.lower[:, None, :]  # (U, 1, D)
        self.upper = objective.upper[:, None, :]
        self.span = self.upper - self.lower
        # Scale of a local step per variable: an offset's range, but for a height
        # the UAV's safe height (eq. 7's scale; the height range, 0..z_span, is
        # several times wider than any height worth trying near a good path).
        k = objective.dim // 2
        self.local_scale = self.span.copy()
        self.local_scale[..., k:] = objective.safe_height_m[:, None, None]

    def evaluate(self, x: np.ndarray) -> PathCosts:
        """Per-path terms of X (U, N, D), clipped in place first; counts U * N."""
        self.objective.encoding.clip(x)
        self.evaluations += x.shape[0] * x.shape[1]
        return self.objective.path_costs(x)

    def score(self, costs: PathCosts, best: PathCosts) -> np.ndarray:
        """J (U, N) of candidates against the other UAVs' current best paths best (U, 1)."""
        return self.objective.total(costs, self.objective.coop(costs, best))

    def uniform(self, n: int) -> np.ndarray:
        """n uniformly random decision vectors per UAV: (U, n, D)."""
        u, _, d = self.lower.shape
        return self.lower + self.span * self.rng.random((u, n, d))

    def result(self, best_x: np.ndarray, best: PathCosts, convergence: list[np.ndarray]
               ) -> OptimizerResult:
        coop = self.objective.coop(best, best)[:, 0]
        cost = self.objective.total(best, coop[:, None])[:, 0]
        conv = np.array(convergence).reshape(len(convergence), -1)
        return OptimizerResult(best_x.copy(), best, coop, cost, conv, conv.sum(axis=1),
                               self.evaluations)


def report(progress: Progress | None, iteration: int, total: int) -> None:
    if progress is not None:
        progress(iteration, total)
