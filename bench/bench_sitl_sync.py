"""Arrival spread flown on ArduPilot SITL: 3 planes and 3 copters, calm and 5 m/s wind.

    .venv/bin/python bench/bench_sitl_sync.py [--speedup 40] [--cases planes-calm,...]

The cases of tests/sitl/test_ardupilot_sync.py (planned with `gcs-planner plan`, flown
with the SITL harness, measured in simulated time). Prints per case and UAV the planned
T*, the measured arrival (the target's MISSION_ITEM_REACHED since the takeoff started),
the difference, and the fleet's spread (max - min of the arrivals).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.sitl.ardupilot import fly_scenario  # noqa: E402
from tests.sitl.conftest import load_sitl_scenario  # noqa: E402
from tests.sitl.harness import missing_binaries  # noqa: E402
from tests.sitl.test_ardupilot_sync import CASES  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=40.0)
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args(argv)
    reason = missing_binaries(["arduplane", "arducopter"])
    if reason:
        print(reason, file=sys.stderr)
        return 2
    print(f"{'case':14s} {'uav':6s} {'T* s':>8s} {'arrival s':>10s} {'diff s':>7s}")
    for case in args.cases.split(","):
        name, wind = CASES[case]
        scenario = load_sitl_scenario(name)
        if wind is not None:
            scenario["wind"] = wind
        started = time.monotonic()
        with tempfile.TemporaryDirectory() as tmp:
            flown = fly_scenario(scenario, Path(tmp), speedup=args.speedup)
        for uav, diff in flown.offsets_s().items():
            print(f"{case:14s} {uav:6s} {flown.t_star_s:8.2f} "
                  f"{flown.flights[uav].arrival_s:10.2f} {diff:+7.2f}")
        print(f"{case:14s} spread {flown.spread_s:.2f} s "
              f"({time.monotonic() - started:.0f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
