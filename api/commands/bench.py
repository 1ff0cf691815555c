"""`gcs-planner bench`: many seeded runs per algorithm, the paper's Table 4, Figures 8 and 9.

Exit status: 0 done; 2 invalid scenario or arguments (nothing written); 1 a run failed
or the output could not be written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path

from api.atomic import write_file_atomically
from gcs_planner.benchmark import BenchmarkResult, run_benchmark
from gcs_planner.scenario import ALGORITHMS, ScenarioError, load_scenario

DEFAULT_ALGORITHMS = "mp-cgwo,gwo,pso,de"  # the paper's comparison (section 4.2)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, metavar="SCENARIO.json")
    parser.add_argument("--runs", type=int, default=50,
                        help="runs per algorithm; run i uses seed SEED+i (default 50, the paper's)")
    parser.add_argument("--algorithms", default=DEFAULT_ALGORITHMS,
                        help=f"comma-separated, from {', '.join(ALGORITHMS)} "
                             f"(default {DEFAULT_ALGORITHMS})")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: the number of cores)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="run on the Dask scheduler at ADDRESS (tcp://host:8786) instead"
                             " of local worker processes; 'local' starts a LocalCluster of"
                             " --workers processes")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed of run 0 (default: the scenario's planner.seed)")
    parser.add_argument("--json", type=Path, required=True, metavar="FILE",
                        help="write the results here; FILE-convergence.png (Fig. 8) and "
                             "FILE-costs.png (Fig. 9) go next to it")


def figure_paths(json_path: Path) -> tuple[Path, Path]:
    """Where Figures 8 and 9 go: next to the JSON file, named after it."""
    stem = json_path.with_suffix("") if json_path.suffix == ".json" else json_path
    return (stem.with_name(stem.name + "-convergence.png"),
            stem.with_name(stem.name + "-costs.png"))


def _fail(message: str, status: int = 2) -> int:
    print(f"gcs-planner bench: {message}", file=sys.stderr)
    return status


def _parse_algorithms(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in names if a not in ALGORITHMS]
    if unknown:
        raise ValueError(f"--algorithms: unknown {', '.join(unknown)}; "
                         f"choose from {', '.join(ALGORITHMS)}")
    if not names:
        raise ValueError("--algorithms: none given")
    if len(set(names)) != len(names):
        raise ValueError(f"--algorithms: repeated in {text!r}")
    return names


def format_table(bench: BenchmarkResult) -> str:
    """Table 4 of the paper (best, worst, mean, std, time per run), plus feasibility."""
    runs = max(r.stats.runs for r in bench.results.values())
    lines = [
        f"Table 4: {bench.scenario}, {runs} runs per algorithm, "
        f"seeds {bench.seed_base}..{bench.seed_base + runs - 1}",
        f"{'Algorithm':<10} {'Best cost':>10} {'Worst cost':>10} {'Mean':>9} {'Std':>8} "
        f"{'Time/s':>8} {'Median/s':>9} {'CPU/s':>7} {'Feasible':>9}",
    ]
    for name, res in bench.results.items():
        s = res.stats
        lines.append(
            f"{name.upper():<10} {s.best:>10.3f} {s.worst:>10.3f} {s.mean:>9.3f} {s.std:>8.3f} "
            f"{s.time_s:>8.3f} {s.median_time_s:>9.3f} {s.cpu_s:>7.3f} "
            f"{f'{s.feasible}/{s.runs}':>9}"
        )
    lines.append("Time/s: mean wall time per run, measured inside the run; CPU/s: mean CPU "
                 "time of the run (steadier on a shared machine).")
    return "\n".join(lines)


def _write(path: Path, data: bytes) -> None:
    write_file_atomically(path, data)


@contextlib.contextmanager
def _executor(dask: str | None, workers: int) -> Iterator[Executor]:
    """Local worker processes, or a Dask cluster's executor (the runs are independent
    tasks; `pure=False`: every run is computed, none shared)."""
    if dask is None:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            yield pool
        return
    from distributed import Client

    from api.cluster import PlanWorkerSetup, local_cluster

    with contextlib.ExitStack() as stack:
        if dask == "local":
            cluster = stack.enter_context(local_cluster(workers))
            client = stack.enter_context(Client(cluster, set_as_default=False))
        else:
            client = stack.enter_context(Client(dask, timeout=5, set_as_default=False))
        client.register_plugin(PlanWorkerSetup())
        yield client.get_executor(pure=False)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from api.plots import convergence_png, cost_distribution_png

    try:
        algorithms = _parse_algorithms(args.algorithms)
    except ValueError as exc:
        return _fail(str(exc))
    if args.runs < 1:
        return _fail(f"--runs must be >= 1, got {args.runs}")
    workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    if workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    if args.seed is not None and args.seed < 0:
        return _fail(f"--seed must be >= 0, got {args.seed}")
    if not args.json.parent.is_dir():
        what = "is not a directory" if args.json.parent.exists() else "does not exist"
        return _fail(f"--json {args.json}: {args.json.parent} {what}")
    if args.json.is_dir():  # found before the runs, not after them
        return _fail(f"--json {args.json}: is a directory; give a file name")
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        return _fail(f"invalid scenario {args.scenario}:\n{exc}")

    total = args.runs * len(algorithms)
    executor = _executor(args.dask, min(workers, total))
    try:
        pool = executor.__enter__()
    except (OSError, TimeoutError) as exc:
        return _fail(f"--dask {args.dask}: cannot reach the scheduler: {exc}", status=1)
    try:
        # the bar only on a terminal: logs and pipes get the table alone
        with tqdm(total=total, unit="run", disable=not sys.stderr.isatty(),
                  file=sys.stderr) as bar:
            bench = run_benchmark(scenario, algorithms, args.runs, pool, seed_base=args.seed,
                                  on_run_done=lambda record: bar.update())
    except Exception as exc:  # a run's own exception, re-raised by the pool
        executor.__exit__(None, None, None)
        return _fail(f"a run failed: {type(exc).__name__}: {exc}", status=1)
    executor.__exit__(None, None, None)

    print(format_table(bench))
    fig8, fig9 = figure_paths(args.json)
    try:
        _write(args.json, (json.dumps(bench.to_json(), indent=2) + "\n").encode())
        _write(fig8, convergence_png(bench))
        _write(fig9, cost_distribution_png(bench))
    except OSError as exc:
        return _fail(f"cannot write results: {exc}", status=1)
    print(f"wrote {args.json}, {fig8}, {fig9}")
    return 0
