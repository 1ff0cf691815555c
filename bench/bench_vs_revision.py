"""solve() time of this tree against another git revision's, side by side.

    python bench/bench_vs_revision.py REV [--scenario scenarios/paper-case1.json]
        [--algorithm mp-cgwo] [--seeds 5] [--rounds 3]

REV's tree is extracted (`git archive`) to a temporary directory; each round runs one
process per tree, alternately, each planning seeds 1..N of its own copy of the
scenario after one warm-up run, and reports the CPU time of every run (a loaded
machine slows both alike; CPU time is steadier than wall time there). Printed: median
and minimum CPU seconds per run of each tree, the ratios this / REV, and whether the
fleet costs agree seed by seed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RUNNER = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from gcs_planner.planner import solve
from gcs_planner.scenario import load_scenario
sc = load_scenario(sys.argv[2])
solve(sc, algorithm=sys.argv[3], seed=0)
out = []
for s in sys.argv[4:]:
    t = time.process_time()
    plan = solve(sc, algorithm=sys.argv[3], seed=int(s))
    out.append([time.process_time() - t, plan.cost])
print(json.dumps(out))
"""


def run_tree(tree: Path, scenario: str, algorithm: str, seeds: list[int]) -> list[list[float]]:
    done = subprocess.run([sys.executable, "-c", RUNNER, str(tree), str(tree / scenario),
                           algorithm, *map(str, seeds)], capture_output=True, text=True,
                          check=True, env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("revision")
    p.add_argument("--scenario", default="scenarios/paper-case1.json")
    p.add_argument("--algorithm", default="mp-cgwo")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    seeds = list(range(1, args.seeds + 1))
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.revision],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        runs: dict[str, list[list[float]]] = {"this": [], args.revision: []}
        for _ in range(args.rounds):
            runs[args.revision] += run_tree(base, args.scenario, args.algorithm, seeds)
            runs["this"] += run_tree(ROOT, args.scenario, args.algorithm, seeds)
    print(f"{args.algorithm} on {args.scenario}, seeds {seeds[0]}..{seeds[-1]}, "
          f"{args.rounds} rounds, CPU s per run")
    cpu = {k: [r[0] for r in v] for k, v in runs.items()}
    for name, times in cpu.items():
        print(f"{name:>12s}: median {statistics.median(times):.4f}  min {min(times):.4f}")
    ratio_med = statistics.median(cpu["this"]) / statistics.median(cpu[args.revision])
    ratio_min = min(cpu["this"]) / min(cpu[args.revision])
    print(f"this / {args.revision}: median {ratio_med:.2f}x, min {ratio_min:.2f}x")
    same = [a[1] == b[1] for a, b in zip(runs["this"], runs[args.revision], strict=True)]
    print(f"fleet costs equal seed by seed: {sum(same)}/{len(same)}")


if __name__ == "__main__":
    main()
