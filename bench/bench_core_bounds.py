"""What bounds one MP-CGWO run of Case 1: where an iteration's time goes, whether
evaluating many runs as one batch would pay, and what the numpy passes of one
evaluation cost on their real sizes.

    python bench/bench_core_bounds.py [--seeds 10]

Prints (all CPU time of this process, time.process_time, steadier than wall time on a
shared machine):
1. time per run (median, min over the seeds) and per iteration;
2. the share of one evaluation's parts over a profiled run (cProfile, cumulative);
3. `FleetObjective.path_costs` on 22 x K candidates per UAV (the iteration's 20 wolves
   + 2 chaotic points, K runs stacked), K = 1, 10, 50: time per path. If the per-path
   time barely falls with K, an evaluation is bound by its arithmetic, not by the
   fixed cost of numpy calls, and batching runs cannot make a run much cheaper;
4. the numpy primitives of one evaluation at Case 1's sizes (66 paths, 7,260 threat
   samples, 660 waypoints).
docs/model.md "Speed" reads these figures.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.objective import FleetObjective  # noqa: E402
from gcs_planner.planner import solve  # noqa: E402
from gcs_planner.scenario import load_scenario  # noqa: E402

CASE1 = ROOT / "scenarios" / "paper-case1.json"
PARTS = {  # function name -> label (cumulative time of each over a profiled run)
    "path_costs_m": "per-path terms (all)",
    "decode_m": "  decoding + terrain at the waypoints",
    "penetration_of_features": "  threat (eq. 8-10)",
    "arc_resample": "  arc-length resampling (separation track)",
    "turn_cost": "  turn term",
    "coop": "cooperation scoring (eq. 11-12 + separation)",
    "gwo_step": "wolf moves, eq. (13)-(19)",
    "select_leaders": "leader selection",
    "search_points": "chaotic local search points, eq. (21)",
}


def cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args(argv)
    sc = load_scenario(CASE1)
    iterations = sc.planner.iterations
    solve(sc, seed=0)  # warm-up
    runs = [cpu(lambda s=s: solve(sc, seed=s)) for s in range(args.seeds)]
    med = statistics.median(runs)
    print(f"Case 1, paper settings, {args.seeds} seeds: {1e3 * med:.1f} ms CPU per run "
          f"(min {1e3 * min(runs):.1f}), {1e3 * med / iterations:.3f} ms per iteration")

    prof = cProfile.Profile()
    prof.runcall(lambda: [solve(sc, seed=s) for s in range(3)])
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # total internal time
    print("\nshare of a run (cProfile, cumulative time of each part; parts nest):")
    for name, label in PARTS.items():
        cum = sum(v[3] for k, v in stats.items() if k[2] == name)
        print(f"  {label:46s} {100.0 * cum / total:5.1f} %")

    obj = FleetObjective.from_scenario(sc)
    rng = np.random.default_rng(0)
    # Candidates like a run's: a pack spread around a path (here the straight line at
    # 1.5 safe heights), +/- 5 % of each variable's range; uniform ones over the whole
    # box would cut through the peaks far more often than any wolf does after the
    # first iterations.
    heights = np.repeat(1.5 * obj.safe_height_m[:, None], obj.dim // 2, axis=1)
    centre = obj.encoding.encode_straight(heights)[:, None, :]
    span = (obj.upper - obj.lower)[:, None, :]
    print("\npath_costs on 22 x K candidates per UAV (K runs as one batch):")
    base = None
    for k in (1, 10, 50):
        x = centre + 0.05 * span * (2.0 * rng.random((obj.uavs, 22 * k, obj.dim)) - 1.0)
        obj.encoding.clip(x)
        obj.path_costs(x)
        reps = max(5, 200 // k)
        t = min(timeit.repeat(lambda x=x: obj.path_costs(x), number=reps, repeat=3)) / reps
        per_path = t / (obj.uavs * 22 * k)
        base = base or per_path
        print(f"  K = {k:3d}: {1e3 * t:8.3f} ms per call, {1e6 * per_path:6.2f} us per path "
              f"({per_path / base:4.2f} of K = 1)")

    a = rng.random(7260) * 100.0 + 1.0
    w = rng.random(3300)
    e = -rng.random(3960)
    m6, f6 = rng.random((6, 6)), rng.random((6, 7260))
    idx = np.arange(7260)
    print("\nnumpy passes at Case 1's sizes (one evaluation makes some sixty such):")
    for label, fn in [("log, 7,260 samples", lambda: np.log(a)),
                      ("sin, 3,300 (5 per waypoint)", lambda: np.sin(w)),
                      ("exp, 3,960 (6 peaks per waypoint)", lambda: np.exp(e)),
                      ("threat prefilter 6x6 @ 6x7,260", lambda: m6 @ f6),
                      ("add, 7,260", lambda: a + a),
                      ("take, 7,260", lambda: a.take(idx))]:
        t = min(timeit.repeat(fn, number=2000, repeat=3)) / 2000
        print(f"  {label:36s} {1e6 * t:7.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
