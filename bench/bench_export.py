"""Benchmark: export Case 2 (6 UAVs) to synchronised missions and files.

Target: <= 20 ms for build_missions + .waypoints + .plan text of the fleet.
Baseline run side by side: pymavlink's own mavwp writer saving the same items
(`MAVWPLoader.save`, which keeps 6 decimals), so the ratio says what the whole export
(geodesy, timing model, read-back, both formats) costs against writing one file format.

    .venv/bin/python bench/bench_export.py [--runs 50] [--planned]

--planned uses gcs_planner.planner.solve's paths (when present) instead of hand-made
paths above the terrain; the export cost does not depend on which.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pymavlink import mavutil, mavwp  # noqa: E402

from gcs_planner.scenario import load_scenario  # noqa: E402
from mission_export.missions import build_missions  # noqa: E402
from mission_export.qgc_plan import format_plan  # noqa: E402
from mission_export.waypoints import format_waypoints  # noqa: E402
from tests.mission_export.hand_paths import hand_paths  # noqa: E402


def export(scenario, paths):
    ms = build_missions(scenario, paths)
    texts = []
    for m in ms.missions:
        texts.append(format_waypoints(m.items))
        texts.append(format_plan(m.items, vehicle_type=ms.vehicle_type,
                                 cruise_speed_mps=m.speed_mps))
    return ms, texts


def pymavlink_save(missions, directory):
    for m in missions.missions:
        loader = mavwp.MAVWPLoader()
        for it in m.items:
            loader.add(mavutil.mavlink.MAVLink_mission_item_message(
                1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.x / 1e7, it.y / 1e7, it.z))
        loader.save(str(Path(directory) / f"{m.uav_id}.waypoints"))


def timed(fn, runs):
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(samples), min(samples)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--planned", action="store_true")
    args = ap.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper-case2.json")
    if args.planned:
        from gcs_planner.planner import solve

        plan = solve(scenario)
        paths = {u.id: u.waypoints_km for u in plan.uavs}
    else:
        paths = hand_paths(scenario)
    ms, _ = export(scenario, paths)  # warm up (imports, caches)
    with tempfile.TemporaryDirectory() as tmp:
        # interleave the two so that load on the shared machine hits both alike
        ours, base = [], []
        for _ in range(args.runs):
            ours.append(timed(lambda: export(scenario, paths), 1)[0])
            base.append(timed(lambda: pymavlink_save(ms, tmp), 1)[0])
    o_med, b_med = statistics.median(ours), statistics.median(base)
    n_items = sum(len(m.items) for m in ms.missions)
    print(f"Case 2: {len(ms.missions)} UAVs, {n_items} items, {args.runs} runs, "
          f"{'planned' if args.planned else 'hand-made'} paths")
    print(f"{'':34s}{'median ms':>10s}{'min ms':>10s}")
    print(f"{'export (missions + both formats)':34s}{o_med:10.2f}{min(ours):10.2f}")
    print(f"{'pymavlink mavwp save (baseline)':34s}{b_med:10.2f}{min(base):10.2f}")
    print(f"ratio export / baseline: {o_med / b_med:.1f}x; target <= 20 ms: "
          f"{'met' if o_med <= 20.0 else 'NOT met'}")
    print(f"T* {ms.arrival_time_s:.1f} s, spread on the files {ms.arrival_spread_s:.2e} s, "
          f"residual uncertainty {ms.residual_uncertainty_s:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
