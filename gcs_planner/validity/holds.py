"""Hold circles: a fixed wing holds (NAV_LOITER_TIME) on a circle around the hold point,
not at the point, so the circle itself must be clear of the terrain, inside the bounds,
outside the airspace zones and clear of the other UAVs while it is flown.

The radius is the schedule's (`UAVSchedule.hold_radius_m`: the vehicle's loiter radius,
or wider when its tightest turn at the circle's fastest ground speed needs it;
gcs_planner/turns.py). The other checks see the hold as a repeated vertex of the track
(a point where the UAV spends hold_s): this one adds the circle. Needs the schedule; a
vehicle that holds on the spot (radius 0) has nothing to add.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.airspace import airspace_for
from gcs_planner.result import FlightTrack
from gcs_planner.terrain import TerrainCoverageError
from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import fmt_point, max_speed_mps, positions_m, to_metres

ORDER = 55
# Points on a circle: an arc between two is under 1/8 of the radius off their chord at
# 24 points, and never more than 25 m apart up to a 95 m radius.
CIRCLE_POINTS = 24
# Time step of the separation check: the other UAV moves at most this far (m) per step.
HOLD_SEPARATION_STEP_M = 25.0
MAX_STEPS = 20_000
BOUNDS_TOLERANCE = 1e-6


def holds_of(track: FlightTrack) -> list[tuple[np.ndarray, float, float]]:
    """The holds of a track: (point (3,) `[x_km, y_km, z_m]`, start s, end s) for each
    repeated vertex the UAV spends time on."""
    pts = np.asarray(track.points_km, dtype=np.float64)
    t = np.asarray(track.times_s, dtype=np.float64)
    held = np.flatnonzero(np.all(pts[1:] == pts[:-1], axis=1) & (t[1:] > t[:-1]))
    return [(pts[k], float(t[k]), float(t[k + 1])) for k in held]


def circle_km(centre: np.ndarray, radius_m: float, points: int = CIRCLE_POINTS) -> np.ndarray:
    """(points, 3) `[x_km, y_km, z_m]` on the horizontal circle around centre."""
    a = np.arange(points) * (2.0 * math.pi / points)
    out = np.repeat(centre[None, :], points, axis=0).astype(np.float64)
    out[:, 0] += 0.001 * radius_m * np.cos(a)
    out[:, 1] += 0.001 * radius_m * np.sin(a)
    return out


def _circle_reasons(view: PlanView, uid: str, centre: np.ndarray, radius_m: float) -> list[str]:
    reasons = []
    ring = circle_km(centre, radius_m)
    where = f"the hold circle ({radius_m:.0f} m radius around {fmt_point(centre)})"
    try:
        ground = np.asarray(view.terrain.height(ring[:, 0], ring[:, 1]), dtype=np.float64)
    except TerrainCoverageError as exc:  # a DEM without data under the circle
        reasons.append(f"{uid}: {where} leaves the terrain data: {exc}")
        ground = None
    limit = view.scenario.limits.min_clearance_m
    if ground is not None:
        clearance = ring[:, 2] - ground
        k = int(np.argmin(clearance))
        if clearance[k] < limit:
            reasons.append(f"{uid}: {where} passes {clearance[k]:.1f} m above the terrain "
                           f"at {fmt_point(ring[k])}, below the minimum {limit:g} m")
    b = view.scenario.bounds
    lo = np.array([b.x_km[0], b.y_km[0]]) - BOUNDS_TOLERANCE
    hi = np.array([b.x_km[1], b.y_km[1]]) + BOUNDS_TOLERANCE
    outside = np.any((ring[:, :2] < lo) | (ring[:, :2] > hi), axis=1)
    if outside.any():
        reasons.append(f"{uid}: {where} leaves the bounds at "
                       f"{fmt_point(ring[int(np.argmax(outside))])} "
                       f"(x_km {list(b.x_km)}, y_km {list(b.y_km)})")
    airspace = airspace_for(view.scenario)
    if airspace:
        zone = airspace.zone_at(ring[:, 0], ring[:, 1], ring[:, 2])
        for z in np.unique(zone[zone >= 0]):
            reasons.append(f"{uid}: {where} enters {airspace.zones[z].name} at "
                           f"{fmt_point(ring[int(np.argmax(zone == z))])}")
    return reasons


def _separation_reason(view: PlanView, held: FlightTrack, centre: np.ndarray, radius_m: float,
                       t0: float, t1: float, radii: dict[str, float]) -> list[str]:
    """The closest any other UAV comes to the circle while `held` flies it."""
    limit = view.scenario.limits.min_separation_m
    if limit <= 0.0:
        return []
    c = to_metres(centre[None, :])[0]
    worst: tuple[float, str, float] | None = None
    for other in view.tracks:
        if other.uav_id == held.uav_id:
            continue
        ot = np.asarray(other.times_s, dtype=np.float64)
        a, b = max(t0, ot[0]), min(t1, ot[-1])
        if b < a:
            continue
        speed = max(max_speed_mps(other.points_km, ot), 1e-9)
        steps = int(min(max(math.ceil((b - a) * speed / HOLD_SEPARATION_STEP_M), 1), MAX_STEPS))
        inner = ot[(ot > a) & (ot < b)]
        times = np.unique(np.concatenate([np.linspace(a, b, steps + 1), inner]))
        p = positions_m(other.points_km, ot, times)
        horizontal = np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) - radius_m
        # the other UAV may be on a circle of its own at the same time
        own = radii.get(other.uav_id, 0.0)
        if own > 0.0:
            for _, h0, h1 in holds_of(other):
                horizontal[(times >= h0) & (times <= h1)] -= own
        d = np.hypot(np.maximum(horizontal, 0.0), p[:, 2] - c[2])
        k = int(np.argmin(d))
        if worst is None or d[k] < worst[0]:
            worst = (float(d[k]), other.uav_id, float(times[k]))
    if worst is None or worst[0] >= limit:
        return []
    d, other_id, t = worst
    return [f"{held.uav_id} and {other_id}: {other_id} comes within {d:.0f} m of "
            f"{held.uav_id}'s hold circle ({radius_m:.0f} m radius) at t = {t:.1f} s, below "
            f"the minimum separation {limit:g} m"]


def check(view: PlanView) -> Finding:
    finding = Finding()
    if view.schedule is None:
        return finding
    radii = {u.uav_id: u.hold_radius_m for u in view.schedule.uavs}
    for track in view.tracks:
        radius = radii.get(track.uav_id, 0.0)
        if radius <= 0.0:
            continue
        for centre, t0, t1 in holds_of(track):
            finding.reasons.extend(_circle_reasons(view, track.uav_id, centre, radius))
            finding.reasons.extend(
                _separation_reason(view, track, centre, radius, t0, t1, radii))
    return finding
