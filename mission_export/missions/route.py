"""Route: mission items read back as the flown route, and the timing model on it.

Works on any mission (ours or one loaded from a file): only the items, the scenario's
origin and terrain (for the terrain frame) and the vehicle profile are used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs_planner.result import FlightTrack
from gcs_planner.scenario import Scenario
from gcs_planner.schedule import route_times
from gcs_planner.timing import FlightTimes
from gcs_planner.vehicles import VehicleProfile, profile_for, uav_profile, with_bank_limit
from gcs_planner.wind import wind_of
from mission_export.geodesy import geodetic_to_local
from mission_export.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LAND,
    CMD_NAV_LOITER_TIME,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_TERRAIN_ALT,
    MissionItemInt,
    plain_frame,
)
from mission_export.missions.build import BuildContext, climb_distance_m
from mission_export.missions.model import (
    MissionBuildError,
    Route,
)

# Terrain-following segments are sampled this densely in the track (as the verification
# samples: <= 100 m).
TERRAIN_SAMPLE_M = 100.0
_NAV_WITH_POSITION = {CMD_NAV_WAYPOINT, CMD_NAV_LOITER_TIME, CMD_NAV_LOITER_UNLIM,
                      CMD_NAV_LAND}


def route_from_items(scenario: Scenario, items: Sequence[MissionItemInt],
                     profile: VehicleProfile | None = None,
                     _xy_cache: dict[tuple[int, int], tuple[float, float]] | None = None
                     ) -> Route:
    """Read a mission (ours or one loaded from a file) back as the route it flies.

    Uses only the items, the scenario's origin and terrain (for the terrain frame) and
    the vehicle profile (takeoff distance when a takeoff carries no position). The
    route ends at the last NAV_WAYPOINT, the target; end actions are not part of it.
    """
    ctx = BuildContext(scenario, profile)
    if not items or items[0].frame not in (FRAME_GLOBAL, FRAME_GLOBAL_INT):
        raise MissionBuildError("item 0 must be home in MAV_FRAME_GLOBAL (altitude AMSL)")
    nav = [it for it in items[1:] if it.command in _NAV_WITH_POSITION | {CMD_NAV_TAKEOFF}]
    takeoff = [it for it in nav if it.command == CMD_NAV_TAKEOFF]
    if len(takeoff) != 1 or nav[0].command != CMD_NAV_TAKEOFF:
        raise MissionBuildError("the mission must start with exactly one NAV_TAKEOFF")
    waypoints = [it for it in nav if it.command == CMD_NAV_WAYPOINT]
    if not waypoints:
        raise MissionBuildError("the mission has no NAV_WAYPOINT (target)")
    target = waypoints[-1]
    speed = [it for it in items if it.command == CMD_DO_CHANGE_SPEED]
    home_amsl = items[0].z

    # geodesy once for every positioned item
    positioned = [items[0]] + [it for it in nav if it.command != CMD_NAV_LAND]
    xy = _items_xy(ctx, positioned, {} if _xy_cache is None else _xy_cache)
    home = np.array([xy[0, 0], xy[0, 1], home_amsl - ctx.origin.alt_amsl_m])

    def z_local(item: MissionItemInt, x: float, y: float) -> float:
        frame = plain_frame(item.frame)
        if frame == FRAME_GLOBAL_RELATIVE_ALT:
            return home[2] + item.z
        if frame == FRAME_GLOBAL:
            return item.z - ctx.origin.alt_amsl_m
        if frame == FRAME_GLOBAL_TERRAIN_ALT:
            return float(ctx.ground(x, y)) + item.z
        raise MissionBuildError(f"item {item.seq}: frame {item.frame} has no altitude")

    points = [home]
    holds = [0.0]
    frames = [FRAME_GLOBAL]
    takeoff_alt = takeoff[0].z
    for k, item in enumerate(positioned[1:], start=1):
        x, y = xy[k]
        if item.command == CMD_NAV_TAKEOFF and item.x == 0 and item.y == 0:
            x, y = _takeoff_position(ctx, home, xy, positioned, takeoff_alt)
        if item.command == CMD_NAV_TAKEOFF:
            p = np.array([x, y, home[2] + takeoff_alt])
        else:
            p = np.array([x, y, z_local(item, x, y)])
        if item.command == CMD_NAV_LOITER_TIME:
            # fly there (unless already there), then hold: a repeated vertex
            frame = plain_frame(item.frame)
            if not np.array_equal(points[-1], p):
                points.append(p)
                holds.append(0.0)
                frames.append(frame)
            points.append(p)
            holds.append(float(item.param1))
            frames.append(frame)
        else:
            points.append(p)
            holds.append(0.0)
            frames.append(plain_frame(item.frame))
        if item is target:
            break
    pts, hold = _terrain_following(ctx, np.array(points), np.array(holds[1:]), frames)
    return Route(
        points_km=pts,
        cruise_start_index=1,
        hold_s=hold,
        takeoff_alt_m=float(takeoff_alt),
        speed_mps=float(speed[0].param2) if speed else None,
        speed_type=float(speed[0].param1) if speed else None,
        acceptance_radius_m=float(target.param2) if target.param2 > 0 else ctx.radius_m,
    )


def _items_xy(ctx: BuildContext, items: Sequence[MissionItemInt],
              cache: dict[tuple[int, int], tuple[float, float]]) -> np.ndarray:
    """Local x_km, y_km of the items' written positions: (K, 2). `cache` (one build's
    scope) saves solving the same inverse problem twice for the same 1e-7 deg pair."""
    todo = [(it.x, it.y) for it in items if (it.x, it.y) not in cache]
    if todo:
        e7 = np.array(todo, dtype=np.float64) / 1e7
        local = geodetic_to_local(ctx.origin, e7[:, 0], e7[:, 1], np.zeros(len(todo)))
        for key, (x, y) in zip(todo, local[:, :2], strict=True):
            cache[key] = (float(x), float(y))
    return np.array([cache[(it.x, it.y)] for it in items], dtype=np.float64)


def _takeoff_position(ctx: BuildContext, home: np.ndarray, xy: np.ndarray,
                      positioned: Sequence[MissionItemInt], alt_m: float) -> tuple[float, float]:
    """A takeoff without lat/lon (another planner's file): the climb runs from home
    towards the next positioned item over the profile's takeoff distance."""
    _, dist_m = ctx.profile.takeoff(alt_m)
    if dist_m == 0.0 or len(positioned) < 3:
        return float(home[0]), float(home[1])
    d = xy[2] - home[:2]
    n = float(np.hypot(*d))
    if n == 0.0:
        return float(home[0]), float(home[1])
    dist_m = climb_distance_m(ctx.profile, alt_m, d / n, ctx.wind)
    return tuple(home[:2] + d / n * dist_m / 1000.0)


def _terrain_following(ctx: BuildContext, pts: np.ndarray, hold: np.ndarray,
                       frames: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Segments ending at a terrain-frame item follow the terrain: the height above the
    model terrain is interpolated, sampled every <= 100 m (what the autopilot flies)."""
    if FRAME_GLOBAL_TERRAIN_ALT not in frames:
        return pts, hold
    out = [pts[:1]]
    out_hold = []
    for j in range(1, pts.shape[0]):
        a, b = pts[j - 1], pts[j]
        n = int(math.ceil(float(np.hypot(*(b[:2] - a[:2]))) * 1000.0 / TERRAIN_SAMPLE_M))
        if frames[j] != FRAME_GLOBAL_TERRAIN_ALT or n <= 1:
            out.append(b[None, :])
            out_hold.append(hold[j - 1])
            continue
        s = np.linspace(0.0, 1.0, n + 1)[1:]
        xy = a[:2] + s[:, None] * (b[:2] - a[:2])
        ga, gb = float(ctx.ground(a[0], a[1])), float(ctx.ground(b[0], b[1]))
        above = (a[2] - ga) + s * ((b[2] - gb) - (a[2] - ga))
        seg = np.column_stack([xy, ctx.ground(xy[:, 0], xy[:, 1]) + above])
        seg[-1] = b
        out.append(seg)
        out_hold += [0.0] * (n - 1) + [hold[j - 1]]
    return np.vstack(out), np.array(out_hold)


def times_from_route(route: Route, scenario: Scenario, speed_mps: float | None = None,
                     profile: VehicleProfile | None = None) -> FlightTimes:
    """The timing model on a route read from items (speed from its DO_CHANGE_SPEED)."""
    prof = with_bank_limit(profile or profile_for(scenario.mission.vehicle_type),
                           scenario.limits.max_bank_deg)
    speed = speed_mps if speed_mps is not None else route.speed_mps
    if speed is None or not speed > 0.0:
        raise MissionBuildError("the mission has no DO_CHANGE_SPEED with a speed > 0")
    return route_times(route, speed, prof, scenario.origin.alt_amsl_m,  # the one schedule
                       wind=wind_of(scenario))


def track_from_items(scenario: Scenario, uav_id: str, items: Sequence[MissionItemInt],
                     profile: VehicleProfile | None = None,
                     _xy_cache: dict[tuple[int, int], tuple[float, float]] | None = None
                     ) -> tuple[FlightTrack, FlightTimes]:
    """The timed track a mission encodes, and its timing (arrival at the radius).
    profile: default the UAV's own (its `vehicle` in the scenario)."""
    if profile is None:
        uav = next((u for u in scenario.fleet if u.id == uav_id), None)
        profile = uav_profile(uav.vehicle if uav else None, scenario.mission.vehicle_type)
    route = route_from_items(scenario, items, profile, _xy_cache)
    times = times_from_route(route, scenario, profile=profile)
    track = FlightTrack(uav_id=uav_id, points_km=route.points_km, times_s=times.times_s,
                        cruise_start_index=route.cruise_start_index,
                        ground_speed_mps=times.ground_speed_mps)
    return track, times


def polyline_length_m(pts: np.ndarray) -> float:
    d = np.diff(pts, axis=0)
    return float(np.sum(np.sqrt((d[:, 0] * 1e3) ** 2 + (d[:, 1] * 1e3) ** 2 + d[:, 2] ** 2)))
