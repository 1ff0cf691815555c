"""A generator of unseen scenarios: fleets of 2-8 UAVs on the paper's terrain with
random peaks in their way, any headings, mixed speed ranges and safe heights.

`generated_scenario(seed)` is a pure function of the seed (numpy's default_rng), so
the suite plans the same 50 fleets every run. The planner settings are the fast
ones of `FAST_PLANNER` (docs/model.md "Generated fleets"): the suite checks that
every plan is flyable or refused at input, not that it is optimal.
"""

from __future__ import annotations

import math

import numpy as np

PAPER_BASE = {"a": 0.1, "b": 0.01, "c": 1.0, "d": 0.1, "e": 0.2, "f": 0.4, "g": 0.02}
FAST_PLANNER = {"population": 10, "iterations": 40}
BOUNDS_KM = (0.0, 100.0)
Z_MAX_M = 800.0


def _terrain_height(base: dict, peaks: list[dict], x: float, y: float) -> float:
    r = math.hypot(x, y)
    z1 = (math.sin(y + base["a"]) + base["b"] * math.sin(x) + base["c"] * math.cos(base["d"] * r)
          + base["e"] * math.cos(y) + base["f"] * math.sin(base["f"] * r)
          + base["g"] * math.cos(y))
    z2 = sum(p["height_m"] * math.exp(-((x - p["center_km"][0]) / p["slope_km"][0]) ** 2
                                      - ((y - p["center_km"][1]) / p["slope_km"][1]) ** 2)
             for p in peaks)
    return max(z1, z2)


def generated_scenario(seed: int) -> dict:
    """Scenario document number `seed` (JSON-ready dict)."""
    rng = np.random.default_rng(seed)
    multirotor = rng.random() < 0.2
    u = int(rng.integers(2, 9))
    lo, hi = BOUNDS_KM
    margin = 2.0
    fleet = []
    lines = []
    for i in range(u):
        reach = (4.0, 18.0) if multirotor else (25.0, 110.0)
        for _ in range(100):
            start = rng.uniform(lo + margin, hi - margin, 2)
            heading = rng.uniform(0.0, 2.0 * math.pi)
            dist = rng.uniform(*reach)
            target = start + dist * np.array([math.cos(heading), math.sin(heading)])
            if np.all((target > lo + margin) & (target < hi - margin)):
                break
        lines.append((start, target))
        if multirotor:
            vmin = float(rng.uniform(3.0, 10.0))
            vmax = float(min(vmin + rng.uniform(2.0, 8.0), 19.0))
        else:
            vmin = float(rng.uniform(22.0, 45.0))
            vmax = float(vmin + rng.uniform(3.0, 25.0))
        fleet.append({"id": f"g{seed}u{i}", "start": [float(start[0]), float(start[1]), 0.0],
                      "target": [float(target[0]), float(target[1]), 0.0],
                      "speed_mps": [round(vmin, 1), round(vmax, 1)],
                      "safe_height_m": float(rng.choice([20, 30, 45, 60, 80, 110]))})
    peaks = []
    for _ in range(int(rng.integers(2, 7))):
        # most peaks sit on some UAV's line: in the way
        start, target = lines[int(rng.integers(0, u))]
        if rng.random() < 0.75:
            c = start + rng.uniform(0.2, 0.8) * (target - start)
        else:
            c = rng.uniform(lo, hi, 2)
        s = float(rng.uniform(1.5, 6.0) if multirotor else rng.uniform(4.0, 12.0))
        peaks.append({"height_m": round(float(rng.uniform(80.0, 350.0)), 1),
                      "center_km": [round(float(c[0]), 3), round(float(c[1]), 3)],
                      "slope_km": [round(s, 2), round(s * float(rng.uniform(0.7, 1.4)), 2)]})
    for uav in fleet:
        sx, sy = uav["start"][:2]
        uav["start"][2] = round(_terrain_height(PAPER_BASE, peaks, sx, sy), 1)  # on the ground
        tx, ty = uav["target"][:2]
        uav["target"][2] = round(_terrain_height(PAPER_BASE, peaks, tx, ty)
                                 + float(rng.uniform(35.0, 150.0)), 1)
    doc = {
        "version": 1, "name": f"generated-{seed}",
        "origin": {"lat_deg": -35.363261, "lon_deg": 149.16523, "alt_amsl_m": 584.0},
        "bounds": {"x_km": list(BOUNDS_KM), "y_km": list(BOUNDS_KM), "z_m": [0.0, Z_MAX_M]},
        "terrain": {"base": PAPER_BASE, "peaks": peaks},
        "fleet": fleet,
        "planner": {**FAST_PLANNER, "waypoints": int(rng.integers(4, 11)), "seed": seed},
        "mission": {"vehicle_type": "multirotor" if multirotor else "fixed_wing",
                    "window_gap": "refuse" if rng.random() < 0.15 else "loiter"},
    }
    return doc
