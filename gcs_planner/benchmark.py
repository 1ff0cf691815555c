"""Many runs of the planners on one scenario: the paper's comparison (section 4.2).

Each run is one `solve` with seed `seed_base + i` (i = 0 .. runs-1, the same seeds for
every algorithm), timed inside the run. The statistics are Table 4's columns (best,
worst, mean, std of the final fleet cost, time per run); the mean convergence curve
is Figure 8 and the final costs are Figure 9's distribution.

Parallelism is the caller's: `run_benchmark` takes a `concurrent.futures.Executor`
(a process pool on the command line, a thread pool in tests, a cluster executor
elsewhere) and never creates one. The run function and its arguments must be
picklable when the executor is a process pool: `run_once` is a module-level function.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass

import numpy as np

from gcs_planner.scenario import Scenario


@dataclass(frozen=True)
class RunRecord:
    """One run of one algorithm.

    cost: final fleet cost (sum of the UAVs' J, eq. 4).
    time_s: wall time of the run, measured inside it (excludes pickling and queueing).
    cpu_s: CPU time of the thread that ran it (less sensitive to a shared machine).
    convergence: (iterations,) fleet cost after each iteration.
    """

    algorithm: str
    seed: int
    cost: float
    feasible: bool
    time_s: float
    cpu_s: float
    convergence: tuple[float, ...]


RunFunction = Callable[[Scenario, str, int], RunRecord]


def run_once(scenario: Scenario, algorithm: str, seed: int) -> RunRecord:
    """Plan `scenario` once with `algorithm` and `seed`; the default run function."""
    from gcs_planner.planner import solve  # planner imports much; keep this module light

    wall0, cpu0 = time.perf_counter(), time.thread_time()
    result = solve(scenario, algorithm=algorithm, seed=seed)
    cpu_s, wall_s = time.thread_time() - cpu0, time.perf_counter() - wall0
    return RunRecord(
        algorithm=algorithm,
        seed=seed,
        cost=float(result.cost),
        feasible=bool(result.verification.feasible),
        time_s=wall_s,
        cpu_s=cpu_s,
        convergence=tuple(float(c) for c in result.convergence),
    )


@dataclass(frozen=True)
class CostStatistics:
    """One row of Table 4 (and a few more columns).

    std is the sample standard deviation (ddof = 1, as MATLAB's `std`, which the
    paper's Table 4 most likely used); 0 for a single run.
    time_s is the mean wall time per run (Table 4's "Time/s"); median_time_s and
    cpu_s (mean CPU time per run) are steadier on a loaded machine.
    """

    runs: int
    best: float
    worst: float
    mean: float
    std: float
    median: float
    time_s: float
    median_time_s: float
    cpu_s: float
    feasible: int


def cost_statistics(
    costs: Sequence[float], times_s: Sequence[float], cpu_s: Sequence[float] | None = None,
    feasible: Sequence[bool] | None = None,
) -> CostStatistics:
    """Table 4's statistics of final costs (R,) and run times (R,)."""
    c = np.asarray(costs, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64)
    if c.ndim != 1 or c.size == 0:
        raise ValueError("costs must be a non-empty 1-D sequence")
    if t.shape != c.shape:
        raise ValueError(f"times_s has shape {t.shape}, costs {c.shape}")
    cpu = t if cpu_s is None else np.asarray(cpu_s, dtype=np.float64)
    return CostStatistics(
        runs=int(c.size),
        best=float(c.min()),
        worst=float(c.max()),
        mean=float(c.mean()),
        std=float(c.std(ddof=1)) if c.size > 1 else 0.0,
        median=float(np.median(c)),
        time_s=float(t.mean()),
        median_time_s=float(np.median(t)),
        cpu_s=float(cpu.mean()),
        feasible=int(c.size if feasible is None else sum(bool(f) for f in feasible)),
    )


def mean_convergence(curves: Sequence[Sequence[float]]) -> np.ndarray:
    """Figure 8: the mean over runs of the per-iteration fleet cost.

    curves: R curves; if their lengths differ (an optimizer that stops early), the
    mean covers the iterations all runs reached. Returns (iterations,).
    """
    if not curves:
        return np.zeros(0)
    n = min(len(c) for c in curves)
    return np.mean(np.asarray([list(c)[:n] for c in curves], dtype=np.float64), axis=0)


@dataclass(frozen=True)
class AlgorithmResult:
    """All runs of one algorithm, in seed order, and their statistics."""

    algorithm: str
    runs: tuple[RunRecord, ...]
    stats: CostStatistics
    mean_convergence: np.ndarray  # (iterations,)

    @property
    def costs(self) -> list[float]:
        return [r.cost for r in self.runs]

    def to_json(self) -> dict:
        s = self.stats
        return {
            "best": s.best,
            "worst": s.worst,
            "mean": s.mean,
            "std": s.std,
            "time_s": s.time_s,
            "costs": self.costs,
            "median": s.median,
            "median_time_s": s.median_time_s,
            "cpu_s": s.cpu_s,
            "runs": s.runs,
            "feasible": s.feasible,
            "seeds": [r.seed for r in self.runs],
            "times_s": [r.time_s for r in self.runs],
            "mean_convergence": [float(v) for v in self.mean_convergence],
        }


@dataclass(frozen=True)
class BenchmarkResult:
    scenario: str
    seed_base: int
    results: dict[str, AlgorithmResult]  # in the order the algorithms were asked for
    population: int = 0  # the scenario's planner settings the runs used
    iterations: int = 0

    def to_json(self) -> dict:
        """The bench JSON (docs/cli.md):
        {"results": {algorithm: {best, worst, mean, std, time_s, costs}}}."""
        return {
            "scenario": self.scenario,
            "seed_base": self.seed_base,
            "population": self.population,
            "iterations": self.iterations,
            "results": {name: r.to_json() for name, r in self.results.items()},
        }


def summarize(algorithm: str, records: Sequence[RunRecord]) -> AlgorithmResult:
    """Statistics of one algorithm's runs (sorted by seed)."""
    runs = tuple(sorted(records, key=lambda r: r.seed))
    stats = cost_statistics(
        [r.cost for r in runs], [r.time_s for r in runs], [r.cpu_s for r in runs],
        [r.feasible for r in runs],
    )
    return AlgorithmResult(
        algorithm=algorithm,
        runs=runs,
        stats=stats,
        mean_convergence=mean_convergence([r.convergence for r in runs]),
    )


def run_benchmark(
    scenario: Scenario,
    algorithms: Sequence[str],
    runs: int,
    executor: Executor,
    *,
    seed_base: int | None = None,
    run: RunFunction = run_once,
    on_run_done: Callable[[RunRecord], None] | None = None,
) -> BenchmarkResult:
    """Run every algorithm `runs` times through `executor`.

    Run i of every algorithm uses seed `seed_base + i` (default: the scenario's
    planner seed), so the result does not depend on the executor or the order in
    which runs finish. `on_run_done` is called in the caller's thread as each run
    completes (a progress bar). A failing run raises its exception here.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if not algorithms:
        raise ValueError("no algorithms given")
    if len(set(algorithms)) != len(algorithms):
        raise ValueError(f"algorithms repeated: {list(algorithms)}")
    base = scenario.planner.seed if seed_base is None else seed_base
    jobs: list[tuple[str, Future[RunRecord]]] = [
        (algorithm, executor.submit(run, scenario, algorithm, base + i))
        for algorithm in algorithms
        for i in range(runs)
    ]
    futures = [f for _, f in jobs]
    try:
        for future in as_completed(futures):
            record = future.result()
            if on_run_done is not None:
                on_run_done(record)
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    by_algorithm: dict[str, list[RunRecord]] = {a: [] for a in algorithms}
    for algorithm, future in jobs:
        by_algorithm[algorithm].append(future.result())
    return BenchmarkResult(
        scenario=scenario.name,
        seed_base=base,
        results={a: summarize(a, recs) for a, recs in by_algorithm.items()},
        population=scenario.planner.population,
        iterations=scenario.planner.iterations,
    )
