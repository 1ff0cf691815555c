"""How repeatable is a PX4 SIH flight? Fly the same planned missions several times at once.

    .venv/bin/python bench/px4_repeat.py [--scenario tests/data/sitl/px4-quads.json]
        [--speed-factor 1] [--fleets 2] [--json FILE]

Plans the scenario once with `gcs-planner plan` (the same plan, bit for bit, for every
fleet), starts `--fleets` copies of its PX4 fleet side by side (one SIH instance per UAV),
flies each fleet with `tests/sitl`'s harness and prints, in simulated seconds, each UAV's
arrival minus T* per fleet, each fleet's arrival spread, and per UAV the largest move of
its arrival between fleets (the run-to-run noise, no model in it).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import statistics
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.sitl.ardupilot import fly_fleet  # noqa: E402
from tests.sitl.conftest import plan_scenario  # noqa: E402
from tests.sitl.px4 import binary_missing, px4_for_mission, wait_started  # noqa: E402


def legs_of(flight: object) -> dict:
    """Each item's reach time and the median horizontal ground speed between reaches."""
    reached = dict(sorted(flight.reached_s.items()))
    start = flight.log.started_s
    times = [t for t in reached.values()]
    speeds = []
    for a, b in zip(times, times[1:], strict=False):
        v = [math.hypot(p.vn_mps, p.ve_mps) for p in flight.log.positions
             if a < p.t_s - start < b]
        speeds.append(round(statistics.median(v), 3) if v else float("nan"))
    return {"reached_s": {k: round(t, 2) for k, t in reached.items()},
            "leg_speed_mps": speeds}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path,
                        default=ROOT / "tests" / "data" / "sitl" / "px4-quads.json")
    parser.add_argument("--speed-factor", type=float, default=1.0)
    parser.add_argument("--fleets", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    reason = binary_missing()
    if reason:
        print(reason)
        return 2
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="px4-repeat-") as tmp:
        plan = plan_scenario(args.scenario, Path(tmp) / "plan")
        t_star = plan["missions"]["arrival_time_s"]
        ids = [m["uav_id"] for m in plan["missions"]["uavs"]]
        dirs = []
        for k in range(args.fleets):
            d = Path(tmp) / f"fleet{k}"
            shutil.copytree(Path(tmp) / "plan", d)
            dirs.append(d)
        results: dict[int, dict] = {}
        errors: dict[int, BaseException] = {}
        with contextlib.ExitStack() as stack:
            fleets = [{u: stack.enter_context(px4_for_mission(
                "copter", d / f"{u}.waypoints", speed_factor=args.speed_factor))
                for u in ids} for d in dirs]
            wait_started([s for f in fleets for s in f.values()])

            def run(k: int) -> None:
                try:
                    results[k] = fly_fleet(dirs[k], fleets[k], sim_timeout_s=400.0,
                                           wall_timeout_s=900.0)
                except BaseException as exc:  # reported below
                    errors[k] = exc

            threads = [threading.Thread(target=run, args=(k,)) for k in range(args.fleets)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
    load = (f"load average {' '.join(f'{x:.2f}' for x in load_before)} -> "
            f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if errors:
        print("failed:", errors, load)
        return 1
    rows = {k: {u: round(f.arrival_s - t_star, 2) for u, f in fl.items()}
            for k, fl in results.items()}
    print(f"T* {t_star:.2f} s, speed factor {args.speed_factor:g}, {args.fleets} fleets at once, "
          + load)
    for k, r in sorted(rows.items()):
        spread = max(r.values()) - min(r.values())
        print(f"fleet {k}: arrival - T* " + "  ".join(f"{u} {v:+.2f}" for u, v in r.items())
              + f"  spread {spread:.2f} s")
    moves = {u: round(max(r[u] for r in rows.values()) - min(r[u] for r in rows.values()), 2)
             for u in ids}
    print("run-to-run move per UAV: " + "  ".join(f"{u} {v:.2f} s" for u, v in moves.items()))
    legs = {k: {u: legs_of(f) for u, f in fl.items()} for k, fl in results.items()}
    for k, fl in sorted(legs.items()):
        for u, r in fl.items():
            print(f"fleet {k} {u}: item reached at " + " ".join(
                f"{seq}:{t:.2f}" for seq, t in r["reached_s"].items())
                  + " | horizontal speed, median per leg " + " ".join(
                f"{v:.2f}" for v in r["leg_speed_mps"]))
    if args.json:
        args.json.write_text(json.dumps({"t_star_s": t_star, "speed_factor": args.speed_factor,
                                         "load_average": load,
                                         "arrival_minus_t_star_s": rows, "moves_s": moves,
                                         "legs": legs}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
