"""DEM terrain benchmark: planning the paper's Case 1 on its analytic terrain (eq. 1-3)
and on a 1,000 x 1,000-cell DEM of the same surface, side by side in one process
(runs interleaved, so machine load hits both alike); prints the median time per run
of each and their ratio (target: DEM <= 1.5x analytic).

The DEM is written by this script with rasterio: eq. (3) sampled at the centres of
100 m cells of UTM zone 55S (EPSG:32755) over Case 1's 100 km x 100 km, so the
sampling runs the whole chain (local frame -> WGS84 -> UTM -> pixel, bilinear).

    python bench/bench_dem.py               # 7 runs each (~30 s)
    python bench/bench_dem.py --runs 15 --algorithm gwo
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.geo.frame import LocalFrame  # noqa: E402
from gcs_planner.planner import solve  # noqa: E402
from gcs_planner.scenario import load_scenario, parse_scenario  # noqa: E402
from gcs_planner.terrain import TerrainModel  # noqa: E402

CASE1 = ROOT / "scenarios" / "paper-case1.json"
CELLS = 1000


def write_case1_dem(path: Path) -> None:
    """Eq. (3) of Case 1 as a CELLS x CELLS float32 GeoTIFF in UTM 55S."""
    import rasterio
    from affine import Affine
    from pyproj import CRS

    case1 = load_scenario(CASE1)
    o = case1.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    utm = CRS.from_epsg(32755)
    # the UTM position of the local frame's centre of the bounds, the grid around it
    cx, cy = frame.transformer_to(utm).transform(50_000.0, 50_000.0)
    cell = 100.0
    west, north = cx - CELLS / 2 * cell - 3000.0, cy + CELLS / 2 * cell + 3000.0
    size = CELLS * cell + 6000.0
    cell = size / CELLS
    cols, rows = np.meshgrid(np.arange(CELLS) + 0.5, np.arange(CELLS) + 0.5)
    ex, ey = west + cols * cell, north - rows * cell
    lx, ly = frame.transformer_from(utm).transform(ex.reshape(-1), ey.reshape(-1))
    model = TerrainModel.from_terrain(case1.terrain)
    z = model.height(np.asarray(lx) / 1000.0, np.asarray(ly) / 1000.0).reshape(CELLS, CELLS)
    with rasterio.open(path, "w", driver="GTiff", width=CELLS, height=CELLS, count=1,
                       dtype="float32", crs=utm,
                       transform=Affine(cell, 0.0, west, 0.0, -cell, north),
                       nodata=-9999.0) as dst:
        dst.write((z + o.alt_amsl_m).astype(np.float32), 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--algorithm", default="mp-cgwo")
    args = ap.parse_args()
    analytic = load_scenario(CASE1)
    with tempfile.TemporaryDirectory() as tmp:
        dem_path = Path(tmp) / "case1-1000.tif"
        write_case1_dem(dem_path)
        doc = json.loads(CASE1.read_text())
        doc["name"] = "paper-case1-dem"
        doc["terrain"] = {"dem": {"path": str(dem_path)}}
        t0 = time.perf_counter()
        dem = parse_scenario(doc)
        load_s = time.perf_counter() - t0
        times: dict[str, list[float]] = {"analytic": [], "dem": []}
        cpu: dict[str, list[float]] = {"analytic": [], "dem": []}
        feasible = {"analytic": 0, "dem": 0}
        for s in (analytic, dem):  # warm-up
            solve(s, algorithm=args.algorithm, seed=0)
        for seed in range(args.runs):
            for name, s in (("analytic", analytic), ("dem", dem)):
                t, c = time.perf_counter(), time.process_time()
                plan = solve(s, algorithm=args.algorithm, seed=seed)
                times[name].append(time.perf_counter() - t)
                cpu[name].append(time.process_time() - c)
                feasible[name] += plan.verification.feasible
    a, d = statistics.median(times["analytic"]), statistics.median(times["dem"])
    print(f"Case 1, {args.algorithm}, paper settings, {args.runs} runs each, interleaved "
          f"(load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)")
    print(f"DEM: {CELLS} x {CELLS} cells (UTM 55S, 100 m), validated and read in {load_s:.2f} s")
    print("wall: elapsed time; CPU: this process's CPU time (less disturbed by other load)")
    print(f"{'terrain':10s} {'wall median s':>14s} {'wall min s':>11s} {'CPU median s':>13s} "
          f"{'feasible':>9s}")
    for name in ("analytic", "dem"):
        print(f"{name:10s} {statistics.median(times[name]):14.4f} {min(times[name]):11.4f} "
              f"{statistics.median(cpu[name]):13.4f} {feasible[name]:>6d}/{args.runs}")
    c_ratio = statistics.median(cpu["dem"]) / statistics.median(cpu["analytic"])
    print(f"ratio DEM / analytic: wall {d / a:.2f}x, CPU {c_ratio:.2f}x (target <= 1.5x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
