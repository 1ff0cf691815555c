"""Calibrate the PX4 multicopter profile on PX4 SITL (SIH quadx): fly and fit.

    .venv/bin/python bench/calibrate_px4.py [--speed-factor 4] [--json FILE]

Flies three quads at once, each a mission built here (not planned) so that one thing
varies at a time: takeoff to 20 / 40 / 60 m, DO_CHANGE_SPEED 4 / 7 / 10 m/s, a straight
400 m leg north, a 90 deg corner, 200 m east to the target (acceptance radius 2 m). From
the flights, in simulated time (`tests/sitl`'s harness), it fits and prints:

- takeoff: time from arming until the takeoff item is reached, against its altitude:
  t = delay + alt / climb (least squares over the three) -> `climb_rate_mps` and the
  delay (spool-up, MPC_TKO_RAMP_T);
- cruise: median ground speed on the middle of the straight leg over the command;
- acceleration: the time lost against flying the straight leg at the command from its
  start, t_lost = v / a (jerk-limited acceleration and deceleration), -> `acceleration_mps2`;
- corner: time of the corner legs against the polyline at the commanded speed;
- the arrival predicted by `PX4_MULTIROTOR` (the timing model) against the flight.

Each figure is printed with the data it came from; docs/calibration.md keeps a run.

    .venv/bin/python bench/calibrate_px4.py --corners [--speed-factor 1] [--json FILE]
    .venv/bin/python bench/calibrate_px4.py --corners --from-json bench/data/FILE

Corners: three quads at 6 / 8 / 10 m/s fly the same level zig-zag (30 m, legs of
`ZIGZAG_LEG_M`, heading changes `ZIGZAG_TURNS_DEG`, alternating sides; intermediate
waypoints at NAV_ACC_RAD). Per corner it prints the slowest horizontal speed around the
corner against PX4's corner speed cap sqrt(MPC_XY_TRAJ_P * MPC_ACC_HOR * radius *
cot(theta / 2)) (`gcs_planner.vehicles.px4_corner_speed_mps`), and the time the corner
cost: the integral of (1 - v(t) / v_cruise) from the middle of the leg before to the
middle of the leg after, v_cruise the median speed of those leg middles. The raw flights
(reach times, horizontal speed at 4 Hz) go into the JSON, so `--from-json` refits.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.timing import flight_times  # noqa: E402
from gcs_planner.vehicles import PX4_MULTIROTOR, px4_corner_speed_mps  # noqa: E402
from mission_export.items import (  # noqa: E402
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    MissionItemInt,
    deg_to_e7,
)
from mission_export.waypoints import write_waypoints  # noqa: E402
from tests.sitl.ardupilot import fly_fleet  # noqa: E402
from tests.sitl.px4 import binary_missing, px4_for_mission, wait_started  # noqa: E402

HOME = (47.3977, 8.5456, 488.0)
CASES = {"q20": (20.0, 4.0), "q40": (40.0, 7.0), "q60": (60.0, 10.0)}  # alt m, speed m/s
LEG_N_M, LEG_E_M = 400.0, 200.0
M_PER_DEG = 111_320.0
CORNER_CASES = {"c6": 6.0, "c8": 8.0, "c10": 10.0}  # commanded ground speed, m/s
CORNER_ALT_M = 30.0
ZIGZAG_LEG_M = 130.0
ZIGZAG_TURNS_DEG = (5.0, 10.0, 20.0, 40.0, 80.0)


def offset(north_m: float, east_m: float) -> tuple[int, int]:
    lat = HOME[0] + north_m / M_PER_DEG
    lon = HOME[1] + east_m / (M_PER_DEG * math.cos(math.radians(HOME[0])))
    return deg_to_e7(lat), deg_to_e7(lon)


def mission(alt_m: float, speed_mps: float, home_east_m: float) -> list[MissionItemInt]:
    nan = math.nan
    h = offset(0.0, home_east_m)
    legs = [offset(LEG_N_M, home_east_m), offset(LEG_N_M, home_east_m + LEG_E_M)]
    items = [
        MissionItemInt(seq=0, frame=FRAME_GLOBAL, command=CMD_NAV_WAYPOINT, x=h[0], y=h[1],
                       z=HOME[2]),
        MissionItemInt(seq=1, frame=FRAME_GLOBAL_RELATIVE_ALT, command=CMD_NAV_TAKEOFF,
                       param4=nan, x=h[0], y=h[1], z=alt_m),
        MissionItemInt(seq=2, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param1=1.0,
                       param2=speed_mps, param3=-1.0),
        MissionItemInt(seq=3, frame=FRAME_GLOBAL_RELATIVE_ALT, command=CMD_NAV_WAYPOINT,
                       param4=nan, x=legs[0][0], y=legs[0][1], z=alt_m),
        MissionItemInt(seq=4, frame=FRAME_GLOBAL_RELATIVE_ALT, command=CMD_NAV_WAYPOINT,
                       param2=2.0, param4=nan, x=legs[1][0], y=legs[1][1], z=alt_m),
        MissionItemInt(seq=5, frame=FRAME_GLOBAL_RELATIVE_ALT, command=CMD_NAV_LOITER_UNLIM,
                       param4=nan, x=legs[1][0], y=legs[1][1], z=alt_m),
    ]
    return items


def zigzag(speed_mps: float, home_east_m: float, radius_m: float = 0.0
           ) -> tuple[list[MissionItemInt], list[float]]:
    """The corner mission: a level zig-zag of ZIGZAG_LEG_M legs turning by
    ZIGZAG_TURNS_DEG, alternately right and left; also each turn's signed angle."""
    nan = math.nan
    h = offset(0.0, home_east_m)
    items = [
        MissionItemInt(seq=0, frame=FRAME_GLOBAL, command=CMD_NAV_WAYPOINT, x=h[0], y=h[1],
                       z=HOME[2]),
        MissionItemInt(seq=1, frame=FRAME_GLOBAL_RELATIVE_ALT, command=CMD_NAV_TAKEOFF,
                       param4=nan, x=h[0], y=h[1], z=CORNER_ALT_M),
        MissionItemInt(seq=2, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param1=1.0,
                       param2=speed_mps, param3=-1.0),
    ]
    north, east, heading = 0.0, home_east_m, 0.0
    turns = [0.0] + [t * (1 if k % 2 == 0 else -1) for k, t in enumerate(ZIGZAG_TURNS_DEG)]
    for k, turn in enumerate(turns):
        heading += turn
        north += ZIGZAG_LEG_M * math.cos(math.radians(heading))
        east += ZIGZAG_LEG_M * math.sin(math.radians(heading))
        lat, lon = offset(north, east)
        items.append(MissionItemInt(
            seq=len(items), frame=FRAME_GLOBAL_RELATIVE_ALT, command=CMD_NAV_WAYPOINT,
            param2=2.0 if k == len(turns) - 1 else radius_m, param4=nan, x=lat, y=lon,
            z=CORNER_ALT_M))
    last = items[-1]
    items.append(MissionItemInt(seq=len(items), frame=FRAME_GLOBAL_RELATIVE_ALT,
                                command=CMD_NAV_LOITER_UNLIM, param4=nan, x=last.x, y=last.y,
                                z=CORNER_ALT_M))
    return items, turns[1:]


def fly_corners(speed_factor: float, workdir: Path, radius_m: float) -> dict:
    """Fly the corner cases; the raw record the fit needs (JSON-ready)."""
    for k, (name, speed) in enumerate(CORNER_CASES.items()):
        write_waypoints(workdir / f"{name}.waypoints", zigzag(speed, 300.0 * k, radius_m)[0])
    load = os.getloadavg()
    with contextlib.ExitStack() as stack:
        sitls = {u: stack.enter_context(px4_for_mission("copter", workdir / f"{u}.waypoints",
                                                        speed_factor=speed_factor))
                 for u in CORNER_CASES}
        wait_started(sitls.values())
        flights = fly_fleet(workdir, sitls, sim_timeout_s=600.0, wall_timeout_s=900.0)
    record = {"speed_factor": speed_factor, "radius_m": radius_m,
              "load_average_before": [round(x, 2) for x in load],
              "load_average_after": [round(x, 2) for x in os.getloadavg()], "flights": {}}
    for name, f in flights.items():
        start = f.log.started_s
        samples, last = [], -1.0
        for p in f.log.positions:
            if p.t_s - last >= 0.25:
                last = p.t_s
                samples.append([round(p.t_s - start, 3), round(math.hypot(p.vn_mps, p.ve_mps), 3)])
        record["flights"][name] = {"speed_mps": CORNER_CASES[name],
                                   "reached_s": {str(k): round(v, 3)
                                                 for k, v in f.reached_s.items()},
                                   "speed_samples": samples}
    return record


def _middle(t_s: np.ndarray, v_s: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The speeds of the middle 40 % of a leg flown from lo to hi."""
    w = hi - lo
    return v_s[(t_s > lo + 0.3 * w) & (t_s < hi - 0.3 * w)]


def fit_corners(record: dict) -> dict:
    """Per corner: slowest speed against PX4's cap, and the time it cost (module doc)."""
    turns = zigzag(1.0, 0.0)[1]
    rows = []
    for name, f in record["flights"].items():
        v_cmd = f["speed_mps"]
        reached = f["reached_s"]
        t_s = np.array([s[0] for s in f["speed_samples"]])
        v_s = np.array([s[1] for s in f["speed_samples"]])
        # PX4 seqs (no home): takeoff 0, speed 1, then the zig-zag's vertices 2, 3, ...
        # the leg into the first corner starts where the takeoff ends (its item, or the
        # DO_CHANGE_SPEED after it, reported reached)
        vertex_t = [reached.get("0", reached.get("1"))] + [reached[str(2 + k)]
                                                          for k in range(len(turns) + 1)]
        for k, turn in enumerate(turns):
            t_in, t_c, t_out = vertex_t[k], vertex_t[k + 1], vertex_t[k + 2]
            a, b = 0.5 * (t_in + t_c), 0.5 * (t_c + t_out)

            cruise = float(np.median(np.concatenate([_middle(t_s, v_s, t_in, t_c),
                                                     _middle(t_s, v_s, t_c, t_out)])))
            window = (t_s >= a) & (t_s <= b)
            lost = float(np.trapezoid(1.0 - v_s[window] / cruise, t_s[window]))
            near = v_s[(t_s > t_c - 3.0) & (t_s < t_c + 3.0)]
            radius = record.get("radius_m") or PX4_MULTIROTOR.acceptance_radius_m
            cap = px4_corner_speed_mps(math.radians(abs(turn)), PX4_MULTIROTOR, radius)
            rows.append({"case": name, "speed_mps": v_cmd, "turn_deg": abs(turn),
                         "cruise_mps": round(cruise, 3), "slowest_mps": round(float(near.min()), 3),
                         "cap_mps": round(min(cap, v_cmd), 3), "lost_s": round(lost, 3)})
    return {"corners": rows}


def fly(speed_factor: float, workdir: Path) -> dict:
    for k, (alt, speed) in enumerate(CASES.values()):
        write_waypoints(workdir / f"{list(CASES)[k]}.waypoints", mission(alt, speed, 300.0 * k))
    with contextlib.ExitStack() as stack:
        sitls = {u: stack.enter_context(px4_for_mission("copter", workdir / f"{u}.waypoints",
                                                        speed_factor=speed_factor))
                 for u in CASES}
        wait_started(sitls.values())
        return fly_fleet(workdir, sitls, sim_timeout_s=600.0, wall_timeout_s=400.0)


def fit(flights: dict) -> dict:
    takeoff_t, alts, rows = [], [], {}
    for uav, (alt, speed) in CASES.items():
        f = flights[uav]
        # PX4 numbers the mission without home: takeoff 0, speed 1, leg end 2, target 3
        # PX4 reports the takeoff reached (seq 0) or only the DO_CHANGE_SPEED after it
        t_takeoff = f.reached_s.get(0, f.reached_s.get(1))
        t_corner = f.reached_s[2]
        t_target = f.arrival_s
        log = f.log
        start = log.started_s
        pos = [(p.t_s - start, math.hypot(p.vn_mps, p.ve_mps)) for p in log.positions]
        leg_s = LEG_N_M / speed
        mid = [v for t, v in pos if t_takeoff + 0.3 * leg_s < t < t_takeoff + 0.7 * leg_s]
        ground = statistics.median(mid) if mid else float("nan")
        lost_s = (t_corner - t_takeoff) - (LEG_N_M - 2.0) / speed
        corner_s = (t_target - t_corner) - (LEG_E_M - 2.0) / speed
        takeoff_t.append(t_takeoff)
        alts.append(alt)
        # the timing model's arrival for this mission
        pts = np.array([[0, 0, 0], [0, 0, alt], [0, LEG_N_M / 1000, alt],
                        [LEG_E_M / 1000, LEG_N_M / 1000, alt]], dtype=float)
        model = flight_times(pts, cruise_start_index=1, takeoff_alt_m=alt, speed_mps=speed,
                             profile=PX4_MULTIROTOR, origin_alt_amsl_m=HOME[2],
                             acceptance_radius_m=2.0).arrival_s
        rows[uav] = {"alt_m": alt, "speed_mps": speed, "takeoff_s": round(t_takeoff, 2),
                     "leg_s": round(t_corner - t_takeoff, 2), "lost_on_leg_s": round(lost_s, 2),
                     "ground_over_command": round(ground / speed, 4),
                     "accel_mps2": round(speed / lost_s, 2) if lost_s > 0 else None,
                     "corner_leg_extra_s": round(corner_s, 2), "arrival_s": round(t_target, 2),
                     "model_arrival_s": round(model, 2),
                     "model_error_s": round(model - t_target, 2)}
    slope, delay = np.polyfit(alts, takeoff_t, 1)
    return {"cases": rows, "takeoff_delay_s": round(float(delay), 2),
            "climb_rate_mps": round(1.0 / float(slope), 3)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-factor", type=float, default=4.0)
    parser.add_argument("--json", type=Path, help="write the figures here too")
    parser.add_argument("--corners", action="store_true",
                        help="fly (or refit) the corner zig-zags instead")
    parser.add_argument("--from-json", type=Path, help="--corners: refit this record")
    parser.add_argument("--radius", type=float, default=0.0,
                        help="--corners: the intermediate waypoints' acceptance radius "
                        "(param2; 0: NAV_ACC_RAD)")
    args = parser.parse_args()
    if args.corners:
        return corners_main(args)
    reason = binary_missing()
    if reason:
        print(reason)
        return 2
    with tempfile.TemporaryDirectory(prefix="calibrate-px4-") as tmp:
        figures = fit(fly(args.speed_factor, Path(tmp)))
    print(f"takeoff: t = {figures['takeoff_delay_s']} s + alt / "
          f"{figures['climb_rate_mps']} m/s (least squares over {len(CASES)} takeoffs)")
    print("case  alt  cmd  takeoff_s  leg_s  lost_s  accel  ground/cmd  corner+s  "
          "arrival  model  model-flight")
    for uav, r in figures["cases"].items():
        print(f"{uav:4}  {r['alt_m']:3.0f}  {r['speed_mps']:3.0f}  {r['takeoff_s']:9.2f}  "
              f"{r['leg_s']:5.1f}  {r['lost_on_leg_s']:6.2f}  {r['accel_mps2'] or 0:5.2f}  "
              f"{r['ground_over_command']:10.4f}  {r['corner_leg_extra_s']:8.2f}  "
              f"{r['arrival_s']:7.2f}  {r['model_arrival_s']:5.1f}  {r['model_error_s']:+.2f}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


def corners_main(args: argparse.Namespace) -> int:
    if args.from_json:
        record = json.loads(args.from_json.read_text())
    else:
        reason = binary_missing()
        if reason:
            print(reason)
            return 2
        with tempfile.TemporaryDirectory(prefix="calibrate-px4-corners-") as tmp:
            record = fly_corners(args.speed_factor, Path(tmp), args.radius)
    if args.json and not args.from_json:  # the flights first: a refit needs only them
        args.json.write_text(json.dumps(record, indent=1))
    figures = fit_corners(record)
    print(f"speed factor {record['speed_factor']:g}, radius {record.get('radius_m', 0.0):g} m, "
          f"load average "
          f"{record['load_average_before']} -> {record['load_average_after']}")
    print("case  cmd  turn_deg  cruise  slowest  cap   lost_s")
    for r in figures["corners"]:
        print(f"{r['case']:4}  {r['speed_mps']:3.0f}  {r['turn_deg']:8.0f}  {r['cruise_mps']:6.2f}"
              f"  {r['slowest_mps']:7.2f}  {r['cap_mps']:4.2f}  {r['lost_s']:6.2f}")
    if args.json and not args.from_json:
        args.json.write_text(json.dumps({**record, **figures}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
