"""MP-CGWO against what a user would reach for, side by side on the same objective.

    python bench/bench_baselines.py [SCENARIO.json] [--runs 5] [--seed 0]

For each seed, in one process and interleaved (so that a loaded machine slows all
three alike):
- ours: `gcs_planner.planner.solve(scenario, algorithm="mp-cgwo", seed=s)`;
- mealpy 3.0 `OriginalGWO` (epoch = iterations, pop_size = population): mealpy
  evaluates one agent per call, so its objective wraps `FleetObjective.evaluate_flat`
  on a (1, U*D) matrix;
- scipy `differential_evolution(vectorized=True)` with a population of `population`
  (an `init` matrix), `maxiter = iterations`, no polishing, no early stop: every
  generation is one `evaluate_flat` call on the whole (P, U*D) population.

All three see the same fleet objective object (`FleetObjective.evaluate_flat`: the sum
of the UAVs' J of eq. (4) on the whole fleet; our plan is scored by it too) and the
same budget: the baselines get as many fleet evaluations as ours made (its path
evaluations / U, chaotic initialisation and local search included), with the
scenario's population (the paper's 20, 150 iterations for ours, section 4.1).
Printed: mean, best and worst final cost, median time per run, and the time ratios
baseline / ours. Times cover the optimisation only (objective built once, outside).
Targets (docs/model.md "Results"): ours below both on mean cost; mealpy >= 15x slower than ours.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.objective import FleetObjective  # noqa: E402
from gcs_planner.optimizers import OPTIMIZERS  # noqa: E402
from gcs_planner.scenario import load_scenario  # noqa: E402


def run_ours(objective, population, iterations, seed):
    """Our MP-CGWO on the same objective object; its plan scored by evaluate_flat.

    Returns (cost, fleet evaluations): the optimizer counts path evaluations (one per
    UAV of each candidate), a fleet evaluation is U of them.
    """
    optimizer = OPTIMIZERS["mp-cgwo"](objective, population, iterations,
                                      np.random.default_rng(seed))
    run = optimizer.run(None)
    cost = float(objective.evaluate_flat(run.best_x.reshape(1, -1))[0])
    return cost, run.evaluations // objective.uavs


def run_mealpy_gwo(objective, lower, upper, population, iterations, seed):
    from mealpy import FloatVar
    from mealpy.swarm_based.GWO import OriginalGWO

    calls = 0

    def obj_func(solution):
        nonlocal calls
        calls += 1
        return float(objective.evaluate_flat(solution[None, :])[0])

    problem = {"bounds": FloatVar(lb=lower, ub=upper), "minmax": "min",
               "obj_func": obj_func, "log_to": None}
    model = OriginalGWO(epoch=iterations, pop_size=population)
    best = model.solve(problem, seed=seed)
    return float(best.target.fitness), calls


def run_scipy_de(objective, lower, upper, population, iterations, seed):
    from scipy.optimize import differential_evolution

    rng = np.random.default_rng(seed)
    calls = 0

    def fleet_cost(x):  # x: (U*D, S) with vectorized=True
        nonlocal calls
        calls += x.shape[1]
        return objective.evaluate_flat(np.ascontiguousarray(x.T))

    res = differential_evolution(
        fleet_cost, list(zip(lower, upper, strict=True)), init=rng.uniform(lower, upper,
        (population, lower.size)), maxiter=iterations, tol=0.0, atol=0.0, polish=False,
        vectorized=True, updating="deferred", seed=seed,
    )
    return float(res.fun), calls


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "paper-case1.json"))
    parser.add_argument("--runs", type=int, default=5, help="seeds per method (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    args = parser.parse_args(argv)
    logging.getLogger("mealpy").setLevel(logging.ERROR)

    scenario = load_scenario(args.scenario)
    objective = FleetObjective.from_scenario(scenario)
    lower = np.asarray(objective.lower, dtype=np.float64).reshape(-1)
    upper = np.asarray(objective.upper, dtype=np.float64).reshape(-1)
    population, iterations = scenario.planner.population, scenario.planner.iterations
    # warm-up (imports, first-call allocations) and our evaluation count
    _, budget = run_ours(objective, population, iterations, args.seed)
    # generations of a population-`population` baseline: the initial one + `rounds`
    rounds = max(1, round(budget / population) - 1)
    print(f"{scenario.name}: {len(scenario.fleet)} UAVs, {lower.size} variables; ours "
          f"{population} x {iterations} = {budget} fleet evaluations; baselines "
          f"{population} x {rounds} (+ initial); {args.runs} seeds")

    methods = {
        "mp-cgwo (ours)": lambda s: run_ours(objective, population, iterations, s),
        "mealpy OriginalGWO": lambda s: run_mealpy_gwo(objective, lower, upper, population,
                                                       rounds, s),
        "scipy DE vectorized": lambda s: run_scipy_de(objective, lower, upper, population,
                                                      rounds, s),
    }
    costs = {m: [] for m in methods}
    times = {m: [] for m in methods}
    cpu = {m: [] for m in methods}
    evaluations = {m: 0 for m in methods}
    for i in range(args.runs):
        seed = args.seed + i
        for name, method in methods.items():
            t0, c0 = time.perf_counter(), time.process_time()
            cost, evals = method(seed)
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
            costs[name].append(cost)
            evaluations[name] = evals
        print(f"  seed {seed}: " + ", ".join(f"{n} {costs[n][-1]:.3f}" for n in methods),
              flush=True)

    ours = "mp-cgwo (ours)"
    t_ours = statistics.median(times[ours])
    c_ours = statistics.median(cpu[ours])
    print()
    print(f"{'method':<22} {'mean cost':>9} {'best':>8} {'worst':>8} {'median s':>9} "
          f"{'x ours':>7} {'CPU s':>7} {'x ours':>7} {'evals/run':>9}")
    for name in methods:
        t, c = statistics.median(times[name]), statistics.median(cpu[name])
        print(f"{name:<22} {statistics.fmean(costs[name]):>9.3f} {min(costs[name]):>8.3f} "
              f"{max(costs[name]):>8.3f} {t:>9.3f} {t / t_ours:>7.1f} {c:>7.3f} "
              f"{c / c_ours:>7.1f} {evaluations[name]:>9}")
    mean_ours = statistics.fmean(costs[ours])
    print()
    for name in methods:
        if name == ours:
            continue
        ratio = statistics.median(times[name]) / t_ours
        cpu_ratio = statistics.median(cpu[name]) / c_ours
        better = mean_ours < statistics.fmean(costs[name])
        print(f"vs {name}: mean cost {'lower' if better else 'NOT lower'} "
              f"({mean_ours:.3f} vs {statistics.fmean(costs[name]):.3f}), "
              f"time ratio {ratio:.1f}x wall, {cpu_ratio:.1f}x CPU")


if __name__ == "__main__":
    main()
