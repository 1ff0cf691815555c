"""Calibrate the timing model's measured constants on ArduPilot SITL, and report its residual.

    .venv/bin/python bench/calibrate_ardupilot.py [--vehicle plane|copter|all]
        [--speedup 40] [--json out/calibration.json]

Flies short hand-made missions (built by `mission_export.build_missions`, so they are
exactly what the planner exports) on ArduPlane / ArduCopter SITL, three instances at a
time, and compares, vertex by vertex, the simulated times the vehicle reached each item
(MISSION_ITEM_REACHED) with the timing model's (`gcs_planner.timing.flight_times`).
What it measures (docs/calibration.md says what each figure means and how it is used):

- takeoff: time from the takeoff start to the end of the climb, and the ground covered
  (plane: full throttle whatever the command; copter: vertical climb);
- cruise: ground speed / commanded speed on the straight part of each leg, against the
  ISA equivalent -> true airspeed ratio at the leg's altitude (planes);
- the time lost or gained around the speed change after the takeoff and at corners
  (what is left once the takeoff and cruise terms are taken out);
- the arrival residual of the whole model per flight: measured - predicted arrival.

Another airframe: run it with that airframe's SITL (GCS_PLANNER_SITL_DIR) and put the
printed constants in a `VehicleProfile` (gcs_planner/vehicles.py).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.atmosphere import eas_to_tas  # noqa: E402
from gcs_planner.scenario import parse_scenario  # noqa: E402
from gcs_planner.timing import flight_times  # noqa: E402
from gcs_planner.vehicles import (  # noqa: E402
    FIXED_WING,
    MULTIROTOR,
    TakeoffSample,
    VehicleProfile,
)
from gcs_planner.wind import Wind  # noqa: E402
from mission_export import build_missions  # noqa: E402
from mission_export.files import write_mission_files  # noqa: E402
from mission_export.missions.build import climb_distance_m  # noqa: E402
from tests.sitl.ardupilot import fly_fleet, start_for_mission, wind_params  # noqa: E402
from tests.sitl.harness import missing_binaries  # noqa: E402

FLAT = {"a": 0.0, "b": 0.0, "c": 0.0, "d": 0.0, "e": 0.0, "f": 0.0, "g": 0.0}


@dataclass(frozen=True)
class Case:
    """One calibration flight: from home (0, 0) along `legs_km` (x, y points after home,
    or x, y, height: a point's own height above the flat ground), cruising
    `safe_height_m` above the flat ground where a point gives no height, at `speed_mps`
    (ground speed asked of the planner; the command is what the exporter makes of it)."""

    name: str
    vehicle: str  # "plane" | "copter"
    home_alt_amsl_m: float
    safe_height_m: float
    speed_mps: float
    legs_km: tuple[tuple[float, ...], ...]
    wind: tuple[float, float] | None = None  # (speed m/s, from deg)


@dataclass
class CaseResult:
    case: Case
    speed_cmd_mps: float
    takeoff_alt_m: float
    model_times_s: list[float]
    model_arrival_s: float
    measured: dict[int, float]
    arrival_s: float
    legs: list[dict] = field(default_factory=list)
    takeoff: dict = field(default_factory=dict)
    # the route after the climb (local [x_km, y_km, z_m]), the launch bearing (unit x, y),
    # the target's acceptance radius: what a re-prediction with other constants needs
    after_climb_km: list[list[float]] = field(default_factory=list)
    heading: tuple[float, float] = (1.0, 0.0)
    radius_m: float = 0.0


def scenario_for(case: Case) -> dict:
    pts = [(0.0, 0.0), *case.legs_km]
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return {
        "version": 1, "name": case.name,
        "origin": {"lat_deg": -35.363261, "lon_deg": 149.165230,
                   "alt_amsl_m": case.home_alt_amsl_m},
        "bounds": {"x_km": [min(xs) - 1, max(xs) + 1], "y_km": [min(ys) - 1, max(ys) + 1],
                   "z_m": [-10, 1000]},
        "terrain": {"base": FLAT, "peaks": []},
        "fleet": [{"id": case.name, "start": [0, 0, 0],
                   "target": _path(case)[-1],
                   "speed_mps": [case.speed_mps * 0.9999, case.speed_mps],
                   "safe_height_m": case.safe_height_m}],
        "mission": {"vehicle_type": "fixed_wing" if case.vehicle == "plane" else "multirotor",
                    "end_action": "loiter"},
        "limits": {"min_clearance_m": 5, "max_climb_deg": 45, "max_dive_deg": 45},
        **({"wind": {"speed_mps": case.wind[0], "from_deg": case.wind[1]}} if case.wind else {}),
    }


def _path(case: Case) -> list[list[float]]:
    return [[0.0, 0.0, 0.0]] + [[p[0], p[1], p[2] if len(p) > 2 else case.safe_height_m]
                                for p in case.legs_km]


def _local(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Small-area east/north metres from the scenario origin (calibration legs are a few km)."""
    lat0, lon0 = -35.363261, 149.165230
    r = 6371008.8
    return np.column_stack([np.radians(lon - lon0) * r * math.cos(math.radians(lat0)),
                            np.radians(lat - lat0) * r])


def analyse(case: Case, mission, flight) -> CaseResult:  # noqa: ANN001
    log = flight.log
    t0 = log.started_s
    pos = log.positions
    t = np.array([p.t_s - t0 for p in pos])
    en = _local(np.array([p.lat_deg for p in pos]), np.array([p.lon_deg for p in pos]))
    alt = np.array([p.alt_rel_m for p in pos])
    gs = np.hypot([p.vn_mps for p in pos], [p.ve_mps for p in pos])
    hud_t = np.array([h.t_s - t0 for h in log.hud])
    hud_as = np.array([h.airspeed_mps for h in log.hud])
    track = mission.track
    times = [float(x) for x in track.times_s]
    # item seq of each track vertex: home 0, end of climb = the takeoff (1), waypoints from 3
    res = CaseResult(case, mission.speed_mps, mission.takeoff_alt_m, times,
                     mission.arrival_s, dict(flight.reached_s), flight.arrival_s)
    # the end of the climb: the first MISSION_ITEM_REACHED (ArduPilot reports the takeoff
    # complete), where the vehicle was then and how fast it went
    first = min(flight.reached_s)
    k = int(np.searchsorted(t, flight.reached_s[first]))
    k = min(k, t.size - 1)
    res.takeoff = {"time_s": float(flight.reached_s[first]), "distance_m": float(np.hypot(*en[k])),
                   "speed_mps": float(gs[k]), "alt_m": float(alt[k])}
    res.after_climb_km = [[float(a) for a in p] for p in track.points_km[2:]]
    p1 = track.points_km[2, :2] - track.points_km[0, :2]
    res.heading = tuple(float(a) for a in p1 / np.hypot(*p1))
    res.radius_m = mission.acceptance_radius_m
    pts = track.points_km[:, :2] * 1000.0
    for j in range(track.cruise_start_index, len(pts) - 1):
        a, b = pts[j], pts[j + 1]
        seg = b - a
        length = float(np.hypot(*seg))
        along = ((en - a) @ seg) / length
        cross = np.abs(((en - a) @ np.array([-seg[1], seg[0]])) / length)
        steady = (along > 0.3 * length) & (along < 0.9 * length) & (cross < 30.0)
        steady &= t > (res.takeoff.get("time_s", 0.0) + 5.0)
        if steady.sum() < 5:
            continue
        tw = t[steady]
        in_hud = (hud_t >= tw.min()) & (hud_t <= tw.max())
        mid_alt = case.home_alt_amsl_m + float(np.median(alt[steady]))
        res.legs.append({"leg": j, "length_m": length, "alt_amsl_m": mid_alt,
                         "ground_speed_mps": float(np.median(gs[steady])),
                         "airspeed_mps": float(np.median(hud_as[in_hud])) if in_hud.any()
                         else math.nan})
    return res


def fly_cases(cases: list[Case], speedup: float, workdir: Path) -> list[CaseResult]:
    results = []
    for i in range(0, len(cases), 3):
        batch = cases[i:i + 3]
        out = workdir / f"batch{i // 3}"
        missions = {}
        for case in batch:
            scenario = parse_scenario(scenario_for(case))
            ms = build_missions(scenario, {case.name: _path(case)})
            write_mission_files(out, ms)
            missions[case.name] = ms.missions[0]
        started = time.monotonic()
        with contextlib.ExitStack() as stack:
            sitls = {}
            for case in batch:
                params = {}
                if case.wind:
                    params = wind_params({"wind": {"speed_mps": case.wind[0],
                                                   "from_deg": case.wind[1]}})
                sitls[case.name] = stack.enter_context(start_for_mission(
                    case.vehicle, out / f"{case.name}.waypoints", speedup=speedup,
                    params=params))
            flights = fly_fleet(out, sitls, wall_timeout_s=600)
        print(f"batch {i // 3}: {', '.join(c.name for c in batch)} flown in "
              f"{time.monotonic() - started:.0f} s wall", file=sys.stderr)
        results += [analyse(c, missions[c.name], flights[c.name]) for c in batch]
    return results


def predict(r: CaseResult, profile: VehicleProfile) -> float:
    """The timing model's arrival for this flight with `profile`'s constants: the route
    re-made with the profile's takeoff distance (the plane climbs along the launch
    heading whatever the NAV_TAKEOFF position says)."""
    wind = Wind(*r.case.wind) if r.case.wind else None
    dist_m = climb_distance_m(profile, r.takeoff_alt_m, np.array(r.heading), wind)
    end = [r.heading[0] * dist_m / 1000.0, r.heading[1] * dist_m / 1000.0, r.takeoff_alt_m]
    pts = np.array([[0.0, 0.0, 0.0], end, *r.after_climb_km])
    return flight_times(pts, cruise_start_index=1, takeoff_alt_m=r.takeoff_alt_m,
                        speed_mps=r.speed_cmd_mps, profile=profile,
                        origin_alt_amsl_m=r.case.home_alt_amsl_m,
                        acceptance_radius_m=r.radius_m, wind=wind).arrival_s


def _lstsq(columns: list[np.ndarray], y: np.ndarray) -> np.ndarray:
    return np.linalg.lstsq(np.column_stack(columns), y, rcond=None)[0]


def fit_plane(results: list[CaseResult], base: VehicleProfile) -> tuple[VehicleProfile, dict]:
    """Takeoff table from the climbs at the reference altitude; TAS ratio
    scale * ISA^k from the cruise legs; the climb-out settling from what is left."""
    ref = [r for r in results if r.case.home_alt_amsl_m == REFERENCE_ALT_M and not r.case.wind]
    table = []
    for h in sorted({r.takeoff_alt_m for r in ref}):
        rs = [r for r in ref if r.takeoff_alt_m == h]
        time_s = float(np.mean([r.takeoff["time_s"] for r in rs]))
        dist_m = float(np.mean([r.takeoff["distance_m"] for r in rs]))
        table.append(TakeoffSample(alt_m=round(h, 1), time_s=round(time_s, 2),
                                   distance_m=round(dist_m)))
    legs = [(leg["alt_amsl_m"], leg["ground_speed_mps"] / r.speed_cmd_mps)
            for r in results if not r.case.wind for leg in r.legs]
    alts, ratios = np.array(legs).T
    ln_scale, k = _lstsq([np.ones_like(alts), np.log(eas_to_tas(alts))], np.log(ratios))
    climb_out = float(np.mean([r.takeoff["speed_mps"] / float(
        np.exp(ln_scale) * eas_to_tas(r.case.home_alt_amsl_m + r.takeoff["alt_m"]) ** k)
        for r in ref]))
    p = replace(base, takeoff_table=tuple(table), tas_exponent=round(float(k), 3),
                airspeed_scale=round(float(np.exp(ln_scale)), 4),
                climb_out_speed_mps=round(climb_out, 2), speed_settle_s=0.0)
    # what is left: -T_s (v_c - v) / v, linear in T_s
    left = np.array([r.arrival_s - predict(r, p) for r in ref])
    x = np.array([-(p.climb_out_speed_mps - r.speed_cmd_mps) / r.speed_cmd_mps for r in ref])
    settle = float(_lstsq([x], left)[0])
    p = replace(p, speed_settle_s=round(settle, 2))
    return p, {"tas_fit_legs": len(legs), "tas_log_residual_max": float(np.max(np.abs(
        np.log(ratios) - ln_scale - k * np.log(eas_to_tas(alts)))))}


def fit_copter(results: list[CaseResult], base: VehicleProfile) -> tuple[VehicleProfile, dict]:
    """Vertical takeoff t0 + h / rate; start/stop c0 + v / a from the straight flights;
    corners kappa * theta * (v - v0) from the flights with corners."""
    calm = [r for r in results if not r.case.wind]
    h = np.array([r.takeoff_alt_m for r in calm])
    tt = np.array([r.takeoff["time_s"] for r in calm])
    t0, per_m = _lstsq([np.ones_like(h), h], tt)
    p = replace(base, takeoff_delay_s=round(float(t0), 2), climb_rate_mps=round(1 / per_m, 3),
                start_stop_s=0.0, acceleration_mps2=1e12, corner_s_per_rad_mps=0.0)
    straight = [r for r in calm if len(r.after_climb_km) == 1]
    v = np.array([r.speed_cmd_mps for r in straight])
    left = np.array([r.arrival_s - predict(r, p) for r in straight])
    c0, per_v = _lstsq([np.ones_like(v), v], left)
    p = replace(p, start_stop_s=round(float(c0), 2), acceleration_mps2=round(1 / per_v, 3))
    cornered = [r for r in calm if _corners_rad(r, 0.0) > 1e-6]
    info = {}
    if cornered:
        # kappa * (theta - theta0)+ * (v - v0): least squares in kappa, kappa v0 for each
        # free angle theta0 on a grid, the best fit kept
        vc = np.array([r.speed_cmd_mps for r in cornered])
        left = np.array([r.arrival_s - predict(r, p) for r in cornered])
        best = None
        for theta0 in np.arange(0.0, 0.605, 0.01):
            theta = np.array([_corners_rad(r, theta0) for r in cornered])
            if np.count_nonzero(theta) < 2:
                continue
            kappa, minus_kv0 = _lstsq([theta * vc, theta], left)
            sse = float(np.sum((left - kappa * theta * vc - minus_kv0 * theta) ** 2))
            if best is None or sse < best[0]:
                best = (sse, float(theta0), float(kappa), float(minus_kv0))
        if best is not None:
            _, theta0, kappa, minus_kv0 = best
            p = replace(p, corner_s_per_rad_mps=round(kappa, 4),
                        corner_free_speed_mps=round(-minus_kv0 / kappa, 2),
                        corner_free_rad=round(theta0, 2))
            info["corner_sse"] = best[0]
    return p, info


def _corners_rad(r: CaseResult, free_rad: float) -> float:
    """The flight's summed heading changes beyond free_rad per corner (radians)."""
    pts = np.array([[0.0, 0.0], *[p[:2] for p in r.after_climb_km]])
    d = np.diff(pts, axis=0)
    total = 0.0
    for a, b in zip(d[:-1], d[1:], strict=True):
        theta = math.acos(float(np.clip(np.dot(a, b) / (np.hypot(*a) * np.hypot(*b)), -1, 1)))
        total += max(theta - free_rad, 0.0)
    return total


REFERENCE_ALT_M = 584.0
# Takeoff height x commanded speed at Canberra's 584 m (straight legs along the launch
# heading, long enough for the speed to settle), then the same flight at other altitudes
# (the equivalent -> true airspeed ratio).
PLANE_CASES = [
    Case(f"p_to{h}_v{v}", "plane", 584.0, h - 10.0, float(v), ((1.2, 0.0), (3.4, 0.0)))
    for h in (50, 100, 150) for v in (15, 22, 28)
] + [
    Case(f"p_alt{a}_v22", "plane", float(a), 60.0, 22.0, ((1.2, 0.0), (3.4, 0.0)))
    for a in (0, 1500, 2500)
] + [
    # the wind triangle: 5 m/s from behind, ahead and across an eastbound flight
    Case(f"p_wind{d}_v22", "plane", 584.0, 60.0, 22.0, ((1.2, 0.0), (3.4, 0.0)), (5.0, d))
    for d in (270.0, 90.0, 0.0)
] + [
    # a 100 m climb and a 100 m descent over 1.2 km legs (4.8 deg)
    Case("p_climb100_v22", "plane", 584.0, 60.0, 22.0,
         ((1.2, 0.0, 60.0), (2.4, 0.0, 160.0), (3.6, 0.0, 160.0))),
    Case("p_desc100_v22", "plane", 584.0, 160.0, 22.0,
         ((1.2, 0.0, 160.0), (2.4, 0.0, 60.0), (3.6, 0.0, 60.0))),
]
# Vertical takeoff to several heights x cruise speeds on one straight leg, then corners.
COPTER_CASES = [
    Case(f"c_to{h}_v{v}", "copter", 584.0, h - 10.0, float(v), ((0.8, 0.0),))
    for h, v in ((20, 3), (40, 6), (60, 9), (30, 10), (80, 7.5), (50, 5))
] + [
    Case("c_corners60_v8", "copter", 584.0, 25.0, 8.0, ((0.4, 0.0), (0.6, 0.35), (1.0, 0.35))),
    Case("c_corners90_v8", "copter", 584.0, 25.0, 8.0, ((0.4, 0.0), (0.4, 0.4), (0.8, 0.4))),
    Case("c_corners30_v9", "copter", 584.0, 25.0, 9.0, ((0.5, 0.0), (0.93, 0.25), (1.43, 0.25))),
    Case("c_corners90_v4", "copter", 584.0, 25.0, 4.0, ((0.3, 0.0), (0.3, 0.3), (0.6, 0.3))),
    Case("c_corners90_v10", "copter", 584.0, 25.0, 10.0, ((0.4, 0.0), (0.4, 0.4), (0.8, 0.4))),
    Case("c_corners45_v6", "copter", 584.0, 25.0, 6.0, ((0.4, 0.0), (0.68, 0.28), (0.68, 0.68))),
    # climbs and descents on a straight line (ArduCopter holds its horizontal speed?)
    Case("c_climb60_v9", "copter", 584.0, 25.0, 9.0,
         ((0.4, 0.0, 25.0), (0.8, 0.0, 85.0), (1.2, 0.0, 25.0))),
    # zig-zags of small corners at speed: 4 x 10 deg and 4 x 20 deg
    Case("c_small10_v10", "copter", 584.0, 25.0, 10.0,
         ((0.25, 0.0), (0.5, 0.0219), (0.75, 0.0), (1.0, 0.0219), (1.25, 0.0))),
    Case("c_small20_v10", "copter", 584.0, 25.0, 10.0,
         ((0.25, 0.0), (0.5, 0.0441), (0.75, 0.0), (1.0, 0.0441), (1.25, 0.0))),
    Case("c_small15_v10", "copter", 584.0, 25.0, 10.0,
         ((0.25, 0.0), (0.5, 0.0329), (0.75, 0.0), (1.0, 0.0329), (1.25, 0.0))),
    Case("c_small20_v6", "copter", 584.0, 25.0, 6.0,
         ((0.25, 0.0), (0.5, 0.0441), (0.75, 0.0), (1.0, 0.0441), (1.25, 0.0))),
    # descents of 20, 40 and 55 m over 400 m at 10 m/s (0.5-1.4 m/s down, under WPNAV_SPEED_DN)
    *[Case(f"c_desc{dz}_v10", "copter", 584.0, 80.0, 10.0,
           ((0.4, 0.0, 80.0), (0.8, 0.0, 80.0 - dz), (1.2, 0.0, 80.0 - dz)))
      for dz in (20, 40, 55)],
    *[Case(f"c_desc55_v{v}", "copter", 584.0, 80.0, float(v),
           ((0.4, 0.0, 80.0), (0.8, 0.0, 25.0), (1.2, 0.0, 25.0))) for v in (8, 9, 9.5)],
    # climbs and descents too steep for the vertical speed limits at this speed
    Case("c_steep_v9", "copter", 584.0, 25.0, 9.0,
         ((0.3, 0.0, 25.0), (0.6, 0.0, 125.0), (0.9, 0.0, 25.0))),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", choices=("plane", "copter", "all"), default="all")
    ap.add_argument("--speedup", type=float, default=40.0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--only", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--from-json", type=Path, default=None,
                    help="refit flights saved by an earlier --json instead of flying")
    args = ap.parse_args(argv)
    reason = missing_binaries(["arduplane", "arducopter"])
    if reason:
        print(reason, file=sys.stderr)
        return 2
    cases = (PLANE_CASES if args.vehicle in ("plane", "all") else []) + \
        (COPTER_CASES if args.vehicle in ("copter", "all") else [])
    if args.only:
        cases = [c for c in cases if c.name in args.only.split(",")]
    if args.from_json:
        results = [_result_from_dict(d) for d in json.loads(args.from_json.read_text())]
        results = [r for r in results if r.case.vehicle in
                   (("plane", "copter") if args.vehicle == "all" else (args.vehicle,))]
    else:
        with tempfile.TemporaryDirectory() as tmp:
            results = fly_cases(cases, args.speedup, Path(tmp))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([{**r.__dict__, "case": r.case.__dict__}
                                         for r in results], indent=1))
    for vehicle, base, fit in (("plane", FIXED_WING, fit_plane),
                               ("copter", MULTIROTOR, fit_copter)):
        rs = [r for r in results if r.case.vehicle == vehicle]
        if not rs:
            continue
        if any(not r.case.wind for r in rs):
            fitted, _ = fit([r for r in rs if not r.case.wind], base)
        else:
            fitted = base  # nothing to fit from: report the in-tree profile only
        print(f"\n{vehicle}: fitted on the calm flights (put them in gcs_planner/vehicles.py)")
        for name in FITTED[vehicle]:
            value = getattr(fitted, name)
            print(f"  {name} = {float(value) if isinstance(value, np.floating) else value!r}")
        print(f"  {'case':24s} {'cmd':>6s} {'takeoff':>7s} {'measured':>9s} "
              f"{'fitted':>9s} {'resid':>6s} {'in-tree':>9s} {'resid':>6s}")
        res_fit, res_tree = [], []
        for r in rs:
            pf, pt = predict(r, fitted), predict(r, base)
            res_fit.append(r.arrival_s - pf)
            res_tree.append(r.arrival_s - pt)
            print(f"  {r.case.name:24s} {r.speed_cmd_mps:6.2f} {r.takeoff_alt_m:7.1f} "
                  f"{r.arrival_s:9.2f} {pf:9.2f} {res_fit[-1]:+6.2f} {pt:9.2f} "
                  f"{res_tree[-1]:+6.2f}")
        print(f"  residual (measured - model), fitted: mean {np.mean(res_fit):+.2f} s, "
              f"max |.| {np.max(np.abs(res_fit)):.2f} s; in-tree profile: mean "
              f"{np.mean(res_tree):+.2f} s, max |.| {np.max(np.abs(res_tree)):.2f} s")
    return 0


FITTED = {
    "plane": ("takeoff_table", "tas_exponent", "airspeed_scale", "climb_out_speed_mps",
              "speed_settle_s"),
    "copter": ("takeoff_delay_s", "climb_rate_mps", "start_stop_s", "acceleration_mps2",
               "corner_s_per_rad_mps", "corner_free_speed_mps", "corner_free_rad"),
}


def _result_from_dict(d: dict) -> CaseResult:
    case = d.pop("case")
    case = Case(**{**case, "legs_km": tuple(tuple(x) for x in case["legs_km"]),
                   "wind": tuple(case["wind"]) if case.get("wind") else None})
    d["measured"] = {int(k): v for k, v in d["measured"].items()}
    d["heading"] = tuple(d["heading"])
    return CaseResult(case=case, **d)


if __name__ == "__main__":
    sys.exit(main())
