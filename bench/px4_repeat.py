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
import shutil
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.sitl.ardupilot import fly_fleet  # noqa: E402
from tests.sitl.conftest import plan_scenario  # noqa: E402
from tests.sitl.px4 import binary_missing, px4_for_mission, wait_started  # noqa: E402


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
    if errors:
        print("failed:", errors)
        return 1
    rows = {k: {u: round(f.arrival_s - t_star, 2) for u, f in fl.items()}
            for k, fl in results.items()}
    print(f"T* {t_star:.2f} s, speed factor {args.speed_factor:g}, {args.fleets} fleets at once")
    for k, r in sorted(rows.items()):
        spread = max(r.values()) - min(r.values())
        print(f"fleet {k}: arrival - T* " + "  ".join(f"{u} {v:+.2f}" for u, v in r.items())
              + f"  spread {spread:.2f} s")
    moves = {u: round(max(r[u] for r in rows.values()) - min(r[u] for r in rows.values()), 2)
             for u in ids}
    print("run-to-run move per UAV: " + "  ".join(f"{u} {v:.2f} s" for u, v in moves.items()))
    if args.json:
        args.json.write_text(json.dumps({"t_star_s": t_star, "speed_factor": args.speed_factor,
                                         "arrival_minus_t_star_s": rows, "moves_s": moves},
                                        indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
