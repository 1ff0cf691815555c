"""Upload benchmark: 6 vehicles x ~20 items, concurrent vs sequential, on loopback.

    .venv/bin/python bench/bench_upload.py [--vehicles 6] [--items 20] [--rounds 3]

The vehicles are MAVSDK MissionRawServer subprocesses (tests/mission_export/
mavsdk_vehicle.py) on 127.0.0.1. Two measurements, each concurrent and
sequential side by side in the same run (medians over the rounds):

- "connect + upload + read-back": `upload_missions` / `upload_mission` as the
  CLI and the HTTP service call them, a fresh connection each time. Dominated by
  waiting for the vehicle's 1 Hz HEARTBEAT (0..1 s per connection).
- "upload + read-back on open links": `VehicleSession.send_mission` and
  `read_mission` on sessions opened beforehand: the mission protocol alone.

Target: the concurrent full upload of 6 x 20 items within 1 s wall.

The vehicles are started a seeded random fraction of a second apart so that
their heartbeat phases are independent, as on a real fleet; started back to
back, their heartbeats line up and a sequential loop would find each next
vehicle's heartbeat just arriving, which no real fleet does.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mission_export.upload import (  # noqa: E402
    UploadOptions,
    VehicleSession,
    upload_mission,
    upload_missions,
)
from tests.fakes.sample_missions import sample_mission  # noqa: E402
from tests.mission_export.mavsdk_vehicle import MavsdkVehicle  # noqa: E402

TARGET_WALL_S = 1.0


def timed(fn) -> float:
    started = time.perf_counter()
    fn()
    return time.perf_counter() - started


def check(results) -> None:
    bad = [r for r in results if not r.ok]
    if bad:
        raise SystemExit(f"upload failed: {bad[0].error}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=6)
    parser.add_argument("--items", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0, help="heartbeat phases of the vehicles")
    args = parser.parse_args()

    options = UploadOptions(total_timeout_s=20.0)
    rng = random.Random(args.seed)
    vehicles = []
    try:
        for _ in range(args.vehicles):
            vehicles.append(MavsdkVehicle())
            time.sleep(rng.random())  # heartbeat phase (1 Hz) independent of the others
        names = [f"uav{i + 1}" for i in range(args.vehicles)]
        missions = {n: sample_mission(args.items, vehicle_index=i) for i, n in enumerate(names)}
        connections = {n: v.connection for n, v in zip(names, vehicles, strict=True)}

        full_conc, full_seq, link_conc, link_seq = [], [], [], []
        for _round in range(args.rounds):
            full_conc.append(timed(lambda: check(
                upload_missions(missions, connections, options=options).values())))
            full_seq.append(timed(lambda: check(
                [upload_mission(connections[n], missions[n], options=options, vehicle=n)
                 for n in names])))

            sessions = {n: VehicleSession.open(connections[n], vehicle=n, options=options)
                        for n in names}
            prepared = {n: sessions[n].prepare(missions[n]) for n in names}

            def transfer(name: str, sessions=sessions, prepared=prepared) -> None:
                session = sessions[name]
                session.send_mission(prepared[name])
                read = session.read_mission()
                if len(read) != len(prepared[name]):
                    raise SystemExit(f"{name}: read back {len(read)} items")

            try:
                with ThreadPoolExecutor(max_workers=len(names)) as pool:
                    link_conc.append(timed(lambda pool=pool: list(pool.map(transfer, names))))
                link_seq.append(timed(lambda: [transfer(n) for n in names]))
            finally:
                for session in sessions.values():
                    session.close()
    finally:
        for vehicle in vehicles:
            vehicle.close()

    def row(label: str, conc: list[float], seq: list[float]) -> str:
        c, s = statistics.median(conc), statistics.median(seq)
        return f"{label:<36}{c:>11.3f} s{s:>12.3f} s{s / c:>9.2f}x"

    print(f"{args.vehicles} vehicles x {args.items} items (home dropped: generic autopilot), "
          f"MAVSDK MissionRawServer on 127.0.0.1, median of {args.rounds} rounds")
    print(f"{'':<36}{'concurrent':>13}{'sequential':>14}{'seq/conc':>10}")
    print(row("connect + upload + read-back", full_conc, full_seq))
    print(row("upload + read-back on open links", link_conc, link_seq))
    wall = statistics.median(full_conc)
    verdict = "met" if wall <= TARGET_WALL_S else "NOT met"
    print(f"target <= {TARGET_WALL_S:g} s wall for the concurrent full upload: {verdict} "
          f"({wall:.3f} s; all rounds: {', '.join(f'{t:.3f}' for t in full_conc)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
