"""Scenarios that cannot work, refused before planning (HTTP 422 / exit status 2).

Each check proves the plan cannot be feasible whatever the optimizer finds, and its
message gives the numbers:
- a target below the minimum clearance (the approach to it cannot keep it);
- a start neither on the ground (within the ground tolerance) nor at the minimum
  clearance;
- speeds the vehicle type cannot be commanded to fly (its profile's speed limits,
  gcs_planner.vehicles, at the true-airspeed ratio of the start's altitude);
- a fixed-wing start on ground rising faster than a takeoff climbs in every
  direction it could launch towards its first waypoint;
- time windows that cannot meet even with the holds allowed: one UAV's earliest
  possible arrival (its straight line at vmax) after another's latest (the widest
  detour the planner gives a path to lose time, at vmin, plus its longest hold).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gcs_planner.terrain import TerrainCoverageError
from gcs_planner.vehicles import profile_for, uav_profile

if TYPE_CHECKING:
    from gcs_planner.scenario import Scenario
    from gcs_planner.terrain import TerrainSurface

# A start this close to the terrain is on the ground (taking off); docs/model.md "Encoding".
ON_GROUND_M = 5.0
# The takeoff check: the climb-out is followed this far (m of ground, the longest
# measured takeoff run is ~600 m) and must stay clear of the ground by this share of
# the height gained (the export's takeoff_climb_reasons rule), on launch bearings
# spaced TAKEOFF_BEARINGS over the cone its first waypoint can lie in.
TAKEOFF_RUN_M = 600.0
TAKEOFF_CLEARANCE_FRACTION = 0.5
TAKEOFF_BEARINGS = 13
TAKEOFF_STEP_M = 20.0


def _clearance_problems(scenario: Scenario, terrain: TerrainSurface) -> list[str]:
    floor = scenario.limits.min_clearance_m
    out = []
    for i, uav in enumerate(scenario.fleet):
        for field in ("start", "target"):
            p = getattr(uav, field)
            agl = p[2] - float(terrain.height(p[0], p[1]))
            if field == "target" and agl < floor:
                out.append(f"fleet.{i}.target ({uav.id}) {list(p)} is {agl:.1f} m above the "
                           f"terrain, below limits.min_clearance_m {floor:g} m: no approach "
                           "to it keeps the minimum clearance")
            if field == "start" and ON_GROUND_M < agl < floor:
                out.append(f"fleet.{i}.start ({uav.id}) {list(p)} is {agl:.1f} m above the "
                           f"terrain: neither on the ground (within {ON_GROUND_M:g} m) nor at "
                           f"limits.min_clearance_m {floor:g} m")
    return out


def _speed_problems(scenario: Scenario) -> list[str]:
    kind = scenario.mission.vehicle_type
    out = []
    for i, uav in enumerate(scenario.fleet):
        profile = uav_profile(uav.vehicle, kind)  # each UAV's own vehicle
        lo, hi = profile.speed_limits_mps
        vmin, vmax = uav.speed_mps
        # the scenario's speeds are ground speeds; the command is the airspeed
        ratio = float(profile.tas_ratio_at(scenario.origin.alt_amsl_m + uav.start[2]))
        if vmin / ratio < lo or vmax / ratio > hi:
            what = "airspeed" if profile.speed_type == "airspeed" else "speed"
            out.append(f"fleet.{i}.speed_mps ({uav.id}) [{vmin:g}, {vmax:g}] m/s: a {kind} "
                       f"is commanded [{lo:g}, {hi:g}] m/s {what} "
                       f"(ground / command {ratio:.3f} there)")
        elif (profile.speed_type == "ground_speed" and profile.top_speed_mps is not None
              and vmin > profile.top_speed_mps):
            out.append(f"fleet.{i}.speed_mps ({uav.id}) [{vmin:g}, {vmax:g}] m/s: the "
                       f"{profile.autopilot} {kind} flies no faster than "
                       f"{profile.top_speed_mps:g} m/s (its top speed), below the "
                       "slowest speed asked")
    return out


def _takeoff_problems(scenario: Scenario, terrain: TerrainSurface) -> list[str]:
    gradient = profile_for(scenario.mission.vehicle_type).takeoff_gradient()
    if gradient is None:
        return []
    k = scenario.planner.waypoints
    # P1 lies 1 / (K+1) of the way along, at most a quarter of the distance aside
    # (encoding.CORRIDOR_HALF_WIDTH): the launch bearing is within this of the target's.
    from gcs_planner.encoding import CORRIDOR_HALF_WIDTH

    cone = math.atan(CORRIDOR_HALF_WIDTH * (k + 1))
    s = np.arange(1, int(TAKEOFF_RUN_M / TAKEOFF_STEP_M) + 1) * TAKEOFF_STEP_M
    out = []
    for i, uav in enumerate(scenario.fleet):
        x0, y0, z0 = uav.start
        ground0 = float(terrain.height(x0, y0))
        if z0 - ground0 > ON_GROUND_M:
            continue  # airborne: no takeoff
        home = max(z0, ground0)
        dx, dy = uav.target[0] - x0, uav.target[1] - y0
        base = math.atan2(dy, dx)
        bearings = base + np.linspace(-cone, cone, TAKEOFF_BEARINGS)
        xs = x0 + np.cos(bearings)[:, None] * s[None, :] / 1000.0
        ys = y0 + np.sin(bearings)[:, None] * s[None, :] / 1000.0
        gained = gradient * s[None, :]
        try:
            ground = terrain.height(xs, ys)
        except TerrainCoverageError:  # a DEM ending near the start: not for us to say
            continue
        short = (home + gained - ground) - TAKEOFF_CLEARANCE_FRACTION * gained
        if np.all(short.min(axis=1) < 0.0):
            worst = float((ground - home).max())
            out.append(
                f"fleet.{i}.start ({uav.id}) {list(uav.start)}: the ground rises up to "
                f"{worst:.0f} m within {TAKEOFF_RUN_M:.0f} m of the start towards the target "
                f"(launch bearings within {math.degrees(cone):.0f} deg of it), faster than a "
                f"fixed-wing takeoff climbs ({math.degrees(math.atan(gradient)):.1f} deg): "
                "move the start")
    return out


def _path_length_bound_m(scenario: Scenario) -> np.ndarray:
    """(U,) the longest path a UAV is given to lose time without holding: the widest
    smooth detour of the repair pass (repair.longest_detour_m), with the climb/dive
    limits' steepest angle. (A path padded with zig-zags could be longer; the
    planner does not pad one: docs/model.md "Holds".)"""
    from gcs_planner.repair import longest_detour_m

    k = scenario.planner.waypoints
    steepest = math.radians(max(scenario.limits.max_climb_deg, scenario.limits.max_dive_deg))
    out = []
    for uav in scenario.fleet:
        start, target = np.array(uav.start, dtype=float), np.array(uav.target, dtype=float)
        start[2] = target[2]  # the ground length; the climb is bounded below
        out.append(longest_detour_m(start, target, k) / math.cos(steepest))
    return np.array(out)


def _window_problems(scenario: Scenario) -> list[str]:
    holds = np.array(scenario.hold_limits_s(), dtype=np.float64)
    if len(scenario.fleet) < 2 or np.all(np.isinf(holds)):
        return []
    starts = np.array([u.start for u in scenario.fleet], dtype=np.float64)
    targets = np.array([u.target for u in scenario.fleet], dtype=np.float64)
    d = targets - starts
    straight = np.sqrt((1000.0 * d[:, 0]) ** 2 + (1000.0 * d[:, 1]) ** 2 + d[:, 2] ** 2)
    speeds = np.array([u.speed_mps for u in scenario.fleet], dtype=np.float64)
    earliest = straight / speeds[:, 1]
    longest = _path_length_bound_m(scenario)
    latest = longest / speeds[:, 0] + holds
    first = int(np.argmax(earliest))
    last = int(np.argmin(latest))
    if earliest[first] <= latest[last]:
        return []
    a, b = scenario.fleet[first], scenario.fleet[last]
    if scenario.mission.window_gap != "loiter":
        hold = "no hold (mission.window_gap \"refuse\")"
    else:
        hold = f"a hold of at most {holds[last]:.0f} s (max_hold_s)"
    return [f"fleet: the time windows cannot meet: {a.id} arrives no earlier than "
            f"{earliest[first]:.0f} s ({straight[first] / 1000:.1f} km straight at "
            f"{a.speed_mps[1]:g} m/s), {b.id} no later than {latest[last]:.0f} s (its "
            f"widest detour {longest[last] / 1000:.1f} km at {b.speed_mps[0]:g} m/s and "
            f"{hold})"]


def input_problems(scenario: Scenario, terrain: TerrainSurface) -> list[str]:
    """Why the scenario cannot give a feasible plan, one line a problem ([] if none)."""
    return (_clearance_problems(scenario, terrain) + _speed_problems(scenario)
            + _takeoff_problems(scenario, terrain) + _window_problems(scenario))
