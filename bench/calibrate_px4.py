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
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.timing import flight_times  # noqa: E402
from gcs_planner.vehicles import PX4_MULTIROTOR  # noqa: E402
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
    args = parser.parse_args()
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


if __name__ == "__main__":
    sys.exit(main())
