"""Checks on exported missions that the track verification does not see: the takeoff
climb against the terrain, and the corners a plane cuts."""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.scenario import Scenario
from gcs_planner.terrain import terrain_for
from mission_export.missions.model import (
    MissionSet,
    UAVMission,
)

# The climb after takeoff must out-climb the terrain under it: the verification checks
# clearance only once the climb is over, and a plane launched up a slope steeper than
# its climb (ArduPlane: ~8 deg, 50 m over 346 m) flies into the hill before that. At
# every point of the climb (straight from home to its end, sampled every 20 m) the UAV
# must be clear of the ground by at least this fraction of the height gained over home.
CLIMB_CLEARANCE_FRACTION = 0.5
CLIMB_SAMPLE_M = 20.0


def takeoff_climb_reasons(scenario: Scenario, missions: MissionSet) -> list[str]:
    """One infeasibility reason per UAV whose takeoff climb comes too close to the
    terrain (see CLIMB_CLEARANCE_FRACTION); [] when every climb is clear."""
    terrain = terrain_for(scenario)
    reasons = []
    for m in missions.missions:
        home, end = m.track.points_km[0], m.track.points_km[m.track.cruise_start_index]
        run_m = float(np.hypot(*(end[:2] - home[:2]))) * 1000.0
        s = np.linspace(0.0, 1.0, max(2, int(math.ceil(run_m / CLIMB_SAMPLE_M)) + 1))[1:]
        pts = home + s[:, None] * (end - home)
        clearance = pts[:, 2] - np.asarray(terrain.height(pts[:, 0], pts[:, 1]))
        short = clearance - CLIMB_CLEARANCE_FRACTION * (pts[:, 2] - home[2])
        k = int(np.argmin(short))
        if short[k] < 0.0:
            x, y, z = pts[k]
            reasons.append(
                f"{m.uav_id}: the takeoff climb passes {clearance[k]:.1f} m above the terrain "
                f"at [{x:.3f} km, {y:.3f} km, {z:.1f} m], {pts[k, 2] - home[2]:.0f} m above "
                f"home: the ground rises about as fast as the climb (launch it another way "
                "or move the start)")
    return reasons


# Corners: the timing model flies the polyline through every waypoint, but a plane
# turns on an arc of radius v^2 / (g tan(bank)) and cuts each corner (ArduPlane starts
# the turn before the waypoint), arriving early by 2 R tan(theta/2) - R theta per
# heading change theta, the tangent capped at half the shorter leg. Measured SITL
# corners of the paper's gentle paths cost < 1 s (docs/missions.md); zig-zags cost tens.
# ArduPlane's default bank limit: ROLL_LIMIT_DEG 45.
PLANE_BANK_DEG = 45.0
GRAVITY_MPS2 = 9.80665


def corner_timing_error_s(mission: UAVMission) -> tuple[float, float]:
    """Estimated early arrival of a plane cutting the corners of its cruise, in s, and
    its sharpest heading change in degrees (see PLANE_BANK_DEG)."""
    xy = mission.track.points_km[mission.track.cruise_start_index:, :2] * 1000.0
    d = np.diff(xy, axis=0)
    n = np.hypot(d[:, 0], d[:, 1])
    d, n = d[n > 1e-6], n[n > 1e-6]  # holds are repeated vertices
    if n.size < 2:
        return 0.0, 0.0
    v = mission.ground_speed_mps
    radius_m = v * v / (GRAVITY_MPS2 * math.tan(math.radians(PLANE_BANK_DEG)))
    theta = np.arccos(np.clip(np.sum(d[:-1] * d[1:], axis=1) / (n[:-1] * n[1:]), -1.0, 1.0))
    tangent = radius_m * np.tan(theta / 2.0)
    capped = np.minimum(tangent, 0.5 * np.minimum(n[:-1], n[1:]))
    # with the tangent capped the arc shrinks in proportion
    arc = radius_m * theta * np.divide(capped, tangent, out=np.ones_like(capped),
                                       where=tangent > 0.0)
    saved_m = np.maximum(2.0 * capped - arc, 0.0)
    return float(np.sum(saved_m) / v), float(np.degrees(theta.max()))


def corner_timing_reasons(scenario: Scenario, missions: MissionSet) -> list[str]:
    """A reason when corner cutting (corner_timing_error_s) would spread the planes'
    arrivals by more than `limits.max_arrival_spread_s`; [] otherwise. Every plane
    arrives early, so what breaks the synchronisation is the difference."""
    if missions.vehicle_type != "fixed_wing" or len(missions.missions) < 2:
        return []
    limit = scenario.limits.max_arrival_spread_s
    errors = {m.uav_id: corner_timing_error_s(m) for m in missions.missions}
    arrivals = {m.uav_id: m.arrival_s - errors[m.uav_id][0] for m in missions.missions}
    first, last = min(arrivals, key=arrivals.get), max(arrivals, key=arrivals.get)
    spread = arrivals[last] - arrivals[first]
    if spread <= limit:
        return []
    return [f"cutting corners at {PLANE_BANK_DEG:.0f} deg bank, {first} (turns up to "
            f"{errors[first][1]:.0f} deg) arrives about {errors[first][0]:.1f} s early and "
            f"{last} {errors[last][0]:.1f} s: arrival spread about {spread:.1f} s, more than "
            f"the allowed {limit:g} s (the timing model flies through every waypoint; "
            "sharp turns come from too many waypoints or too few iterations)"]
