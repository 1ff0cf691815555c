"""Corner timing: the timing model flies the polyline through every waypoint, but a
plane turns on an arc of radius v^2 / (g tan(bank)) and cuts each corner (ArduPlane
starts the turn before the waypoint), arriving early by 2 R tan(theta/2) - R theta per
heading change theta, the tangent capped at half the shorter leg. Measured SITL corners
of the paper's gentle paths cost < 1 s (docs/missions.md); zig-zags cost tens. What
breaks the synchronisation is the difference between the planes: a reason when it
spreads the arrivals by more than `limits.max_arrival_spread_s`. Needs the vehicle
(fixed wing only) and the schedule (ground speeds, arrivals).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from gcs_planner.result import FlightTrack
from gcs_planner.validity import Finding, PlanView

ORDER = 70
# ArduPlane's default bank limit: ROLL_LIMIT_DEG 45.
PLANE_BANK_DEG = 45.0
GRAVITY_MPS2 = 9.80665


def corner_time_saved_s(track: FlightTrack, ground_speed_mps: float) -> tuple[float, float]:
    """Estimated early arrival of a plane cutting the corners of its cruise, in s, and
    its sharpest heading change in degrees (see PLANE_BANK_DEG)."""
    xy = np.asarray(track.points_km)[track.cruise_start_index:, :2] * 1000.0
    d = np.diff(xy, axis=0)
    n = np.hypot(d[:, 0], d[:, 1])
    d, n = d[n > 1e-6], n[n > 1e-6]  # holds are repeated vertices
    if n.size < 2:
        return 0.0, 0.0
    v = ground_speed_mps
    radius_m = v * v / (GRAVITY_MPS2 * math.tan(math.radians(PLANE_BANK_DEG)))
    theta = np.arccos(np.clip(np.sum(d[:-1] * d[1:], axis=1) / (n[:-1] * n[1:]), -1.0, 1.0))
    tangent = radius_m * np.tan(theta / 2.0)
    capped = np.minimum(tangent, 0.5 * np.minimum(n[:-1], n[1:]))
    # with the tangent capped the arc shrinks in proportion
    arc = radius_m * theta * np.divide(capped, tangent, out=np.ones_like(capped),
                                       where=tangent > 0.0)
    saved_m = np.maximum(2.0 * capped - arc, 0.0)
    return float(np.sum(saved_m) / v), float(np.degrees(theta.max()))


def corner_reasons(tracks: Sequence[FlightTrack], ground_speed_mps: Mapping[str, float],
                   arrival_s: Mapping[str, float], limit_s: float) -> list[str]:
    """A reason when corner cutting would spread the planes' arrivals by more than
    `limit_s`; [] otherwise."""
    if len(tracks) < 2:
        return []
    errors = {t.uav_id: corner_time_saved_s(t, ground_speed_mps[t.uav_id]) for t in tracks}
    arrivals = {uid: arrival_s[uid] - errors[uid][0] for uid in errors}
    first, last = min(arrivals, key=arrivals.get), max(arrivals, key=arrivals.get)
    spread = arrivals[last] - arrivals[first]
    if spread <= limit_s:
        return []
    return [f"cutting corners at {PLANE_BANK_DEG:.0f} deg bank, {first} (turns up to "
            f"{errors[first][1]:.0f} deg) arrives about {errors[first][0]:.1f} s early and "
            f"{last} {errors[last][0]:.1f} s: arrival spread about {spread:.1f} s, more than "
            f"the allowed {limit_s:g} s (the timing model flies through every waypoint; "
            "sharp turns come from too many waypoints or too few iterations)"]


def check(view: PlanView) -> Finding:
    if view.profile is None or view.profile.vehicle_type != "fixed_wing" or view.schedule is None:
        return Finding()
    uavs = {u.uav_id: u for u in view.schedule.uavs}
    return Finding(reasons=corner_reasons(
        view.tracks, {uid: u.ground_speed_mps for uid, u in uavs.items()},
        {uid: u.arrival_s for uid, u in uavs.items()},
        view.scenario.limits.max_arrival_spread_s))
