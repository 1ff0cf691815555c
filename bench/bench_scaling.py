"""Scaling of the planner with the fleet and the waypoints: time per MP-CGWO run (paper
settings otherwise) and the share of each term of the objective, for fleets of lanes.

    OMP_NUM_THREADS=1 python bench/bench_scaling.py     # 3..100 UAVs x 10, 20, 40 waypoints
    python bench/bench_scaling.py --uavs 50,100 --waypoints 10
    python bench/bench_scaling.py --write-scenario scenarios/fleet-50-lanes.json --uavs 50

The fleets (`lanes`): U UAVs from the west edge to the east edge of Table 1's terrain,
starts spread evenly over y, each group of three neighbours swapping their lanes
(every UAV crosses its neighbours: the separation term has work to do, as in a real
fleet, but not every UAV near every other at once). `--traffic crossing` uses the
earlier benchmark's fleet instead (targets permuted over the whole field: every UAV
crosses most others near the same time, the separation work grows with U^2 whatever
the pruning: the conflicts are real).

Time per run is measured unprofiled, as wall time and as the process's CPU time (the
steadier figure on a shared machine: other load stretches the wall time more than the
CPU time). The shares come from one profiled run (cProfile, cumulative time of each
term's functions over the run's total): fuel, angle, height (with the terrain under
the waypoints), threat, the time windows (eq. 11-12 pair cost), separation
(resampling, pairs, closed form), verification, the path geometry (path_costs_m's own
array work: segments, lengths, samples) and the rest (the optimizer's updates,
decoding, bookkeeping). Compare the rows of one run, not figures of different runs.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.planner import solve  # noqa: E402
from gcs_planner.scenario import Scenario, load_scenario, parse_scenario  # noqa: E402

CASE1 = ROOT / "scenarios" / "paper-case1.json"

# Term -> the functions whose cumulative time is that term's (module path, function).
TERMS = {
    "fuel": [("costs/fuel.py", "fuel_cost")],
    "angle": [("costs/angle.py", "angle_cost")],
    "height": [("costs/height.py", "height_cost"), ("encoding.py", "_height_of_features")],
    "threat": [("costs/threat.py", "penetration_of_features")],
    "windows": [("costs/coop.py", "coop_cost")],
    "separation": [("costs/coop.py", "arc_resample"), ("costs/sweep.py", "separation_swept"),
                   ("costs/coop.py", "separation_against"),
                   ("costs/coop.py", "separation_cost"),
                   ("objective.py", "_references_closest")],
    # The planner calls the checker itself (verify_tracks is it for outside callers).
    "verification": [("validity/__init__.py", "check_plan")],
}
# The path geometry itself (segments, lengths, samples, windows): path_costs_m's own time.
OWN = {"geometry": [("objective.py", "path_costs_m")]}


def lanes_data(uavs: int, waypoints: int, base: dict) -> dict:
    fleet = []
    for i in range(uavs):
        g, r = divmod(i, 3)
        j = g * 3 + 2 - r if g * 3 + 2 < uavs else i  # swap within groups of three
        y0 = 2.0 + 96.0 * (i + 0.5) / uavs
        y1 = 2.0 + 96.0 * (j + 0.5) / uavs
        fleet.append({"id": f"u{i:03d}", "start": [1.0, round(y0, 3), 0.0],
                      "target": [99.0, round(y1, 3), 70.0], "speed_mps": [40, 60],
                      "safe_height_m": 40 + 10 * (i % 6)})
    return {**base, "name": f"fleet-{uavs}-lanes", "fleet": fleet,
            "planner": {**base["planner"], "waypoints": waypoints}}


def crossing_data(uavs: int, waypoints: int, base: dict) -> dict:
    fleet = []
    for i in range(uavs):
        y0 = 2.0 + 96.0 * (i + 0.5) / uavs
        y1 = 98.0 - 96.0 * ((i * 7) % uavs + 0.5) / uavs
        fleet.append({"id": f"u{i:03d}", "start": [1.0, round(y0, 3), 0.0],
                      "target": [99.0, round(y1, 3), 70.0], "speed_mps": [40, 60],
                      "safe_height_m": 40 + 10 * (i % 6)})
    return {**base, "name": f"fleet-{uavs}-crossing", "fleet": fleet,
            "planner": {**base["planner"], "waypoints": waypoints}}


def shares(scenario: Scenario, seed: int) -> tuple[dict[str, float], float]:
    prof = cProfile.Profile()
    prof.enable()
    solve(scenario, algorithm="mp-cgwo", seed=seed)
    prof.disable()
    stats = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    total = sum(tt for _, _, tt, _, _ in stats.values())
    out = {}
    for term, funcs in TERMS.items():
        ct = 0.0
        for (path, _, name), (_, _, _, cum, _) in stats.items():
            if any(path.endswith(p) and name == f for p, f in funcs):
                ct += cum
        out[term] = ct / total
    for term, funcs in OWN.items():
        out[term] = sum(tt for (path, _, name), (_, _, tt, _, _) in stats.items()
                        if any(path.endswith(p) and name == f for p, f in funcs)) / total
    out["rest"] = max(0.0, 1.0 - sum(out.values()))
    return out, total


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--uavs", default="3,12,24,50,100")
    p.add_argument("--waypoints", default="10,20,40")
    p.add_argument("--runs", type=int, default=1, help="timed runs per cell (median)")
    p.add_argument("--traffic", choices=("lanes", "crossing"), default="lanes")
    p.add_argument("--sweep-from", type=int, default=None,
                   help="UAVs from which the separation term sweeps (objective.SWEEP_MIN_UAVS)")
    p.add_argument("--no-shares", action="store_true", help="skip the profiled runs")
    p.add_argument("--write-scenario", type=Path, default=None,
                   help="write the (first) fleet as a scenario file and stop")
    args = p.parse_args()
    if args.sweep_from is not None:
        import gcs_planner.objective as objective
        objective.SWEEP_MIN_UAVS = args.sweep_from
    base = load_scenario(CASE1).model_dump(mode="json")
    make = lanes_data if args.traffic == "lanes" else crossing_data
    uav_counts = [int(v) for v in args.uavs.split(",")]
    waypoint_counts = [int(v) for v in args.waypoints.split(",")]
    if args.write_scenario:
        data = make(uav_counts[0], waypoint_counts[0], base)
        parse_scenario(data)
        args.write_scenario.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.write_scenario} ({uav_counts[0]} UAVs)")
        return 0
    print(f"MP-CGWO, {args.traffic} fleets, paper settings otherwise (20 wolves, 150"
          f" iterations); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    head = f"{'UAVs':>5} {'wp':>3} {'wall s':>7} {'CPU s':>7} {'CPU/U':>6} {'feas':>5}"
    if not args.no_shares:
        head += " " + " ".join(f"{t[:6]:>6}" for t in [*TERMS, *OWN, "rest"])
    print(head)
    for u in uav_counts:
        for k in waypoint_counts:
            scenario = parse_scenario(make(u, k, base))
            times, cpu, feasible = [], [], 0
            for seed in range(args.runs):
                t0, c0 = time.perf_counter(), time.process_time()
                plan = solve(scenario, algorithm="mp-cgwo", seed=seed)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                feasible += plan.verification.feasible
            med, med_cpu = statistics.median(times), statistics.median(cpu)
            line = (f"{u:5d} {k:3d} {med:7.2f} {med_cpu:7.2f} {med_cpu / u:6.3f}"
                    f" {feasible:>2d}/{args.runs:<2d}")
            if not args.no_shares:
                part, _ = shares(scenario, 0)
                line += " " + " ".join(f"{100 * part[t]:5.1f}%" for t in [*TERMS, *OWN, "rest"])
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
