"""Item building: a UAV's path -> its mission items (home, takeoff, speed, [hold],
waypoints, target, end action), with a placeholder speed until the synchronisation.

`BuildContext` holds what every step needs of the scenario (origin, terrain, altitude
frame, vehicle profile, acceptance radius); the route reader uses it too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs_planner.result import Point3
from gcs_planner.scenario import UAV, Scenario
from gcs_planner.terrain import terrain_for
from gcs_planner.vehicles import VehicleProfile, profile_for, with_bank_limit
from gcs_planner.wind import Wind, wind_components, wind_of
from mission_export.geodesy import geodetic_to_local, local_to_geodetic
from mission_export.items import (
    ALTITUDE_FRAMES,
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LAND,
    CMD_NAV_LOITER_TIME,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    SPEED_TYPE_PARAM,
    MissionItemInt,
    deg_to_e7,
)
from mission_export.missions.model import (
    MAX_ACCEPTANCE_RADIUS_M,
    MissionBuildError,
)

# The takeoff ends this far above the UAV's safe height over the ground below it, so
# the cruise starts with margin (safe heights apply from the end of the climb: docs/model.md).
TAKEOFF_MARGIN_M = 10.0
# A plane must reach the end of its climb well before the first waypoint, with room
# to turn towards it.
TAKEOFF_MAX_FRACTION = 0.8
# A start this far above the terrain is not "on the ground" (docs/model.md "Encoding").
START_ABOVE_GROUND_NOTE_M = 5.0


def _position_item(seq: int, command: int, frame: int, lat: float, lon: float, z: float,
                   params: tuple[float, float, float, float]) -> MissionItemInt:
    return MissionItemInt(seq=seq, frame=frame, command=command, param1=params[0],
                          param2=params[1], param3=params[2], param4=params[3],
                          x=deg_to_e7(lat), y=deg_to_e7(lon), z=float(z))


class BuildContext:
    """What every step needs of the scenario: origin, terrain, frame, profile."""

    def __init__(self, scenario: Scenario, profile: VehicleProfile | None) -> None:
        self.scenario = scenario
        self.origin = scenario.origin
        self.terrain = terrain_for(scenario)
        self.frame = ALTITUDE_FRAMES[scenario.mission.altitude_frame]
        # the scenario's bank limit, if it sets one, is what the turns are flown at
        self.profile = with_bank_limit(profile or profile_for(scenario.mission.vehicle_type),
                                       scenario.limits.max_bank_deg)
        self.wind = wind_of(scenario)
        radius = scenario.mission.acceptance_radius_m
        if radius is not None and self.profile.vehicle_type == "fixed_wing":
            if radius > MAX_ACCEPTANCE_RADIUS_M:
                raise MissionBuildError(
                    f"mission.acceptance_radius_m: {radius} m is more than ArduPlane stores "
                    f"({MAX_ACCEPTANCE_RADIUS_M:.0f} m, one byte)")
            radius = max(1.0, float(round(radius)))  # ArduPlane keeps whole metres
        self.radius_m = float(radius or self.profile.acceptance_radius_m)

    def ground(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
        return np.asarray(self.terrain.height(x_km, y_km), dtype=np.float64)

    def frame_alt(self, pts_km: np.ndarray, home_z_m: float, frame: int) -> np.ndarray:
        """Local z_m -> the item altitude in `frame`. pts_km: (K, 3)."""
        if frame == FRAME_GLOBAL_RELATIVE_ALT:
            return pts_km[:, 2] - home_z_m
        if frame == FRAME_GLOBAL:
            return self.origin.alt_amsl_m + pts_km[:, 2]
        return pts_km[:, 2] - self.ground(pts_km[:, 0], pts_km[:, 1])


def check_path(uav: UAV, path: Sequence[Point3] | np.ndarray) -> np.ndarray:
    pts = np.asarray(path, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        raise MissionBuildError(f"{uav.id}: path must be [start, P1..Pn, target] points "
                                f"[x_km, y_km, z_m], got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise MissionBuildError(f"{uav.id}: path holds NaN or infinite coordinates")
    seg_km = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    if np.any(seg_km == 0.0):
        i = int(np.flatnonzero(seg_km == 0.0)[0])
        raise MissionBuildError(f"{uav.id}: path points {i} and {i + 1} have the same x, y "
                                "(a vertical segment cannot be flown as waypoints)")
    return pts


def climb_distance_m(p: VehicleProfile, alt_m: float, bearing_en: np.ndarray,
                     wind: Wind | None) -> float:
    """Ground covered by a takeoff to `alt_m` along `bearing_en` (unit east/north): the
    measured calm-air distance, plus the wind's drift along it over the climb time for a
    plane (it climbs through the air mass; a multirotor holds its position)."""
    time_s, dist_m = p.takeoff(alt_m)
    if wind is None or dist_m == 0.0:
        return dist_m
    along, _ = wind_components(wind, np.asarray(bearing_en, dtype=np.float64)[None, :])
    return max(dist_m + float(along[0]) * time_s, 0.0)


def _takeoff(ctx: BuildContext, uav: UAV, home: np.ndarray, first: np.ndarray
             ) -> tuple[float, np.ndarray]:
    """Takeoff altitude above home and the end-of-climb point (local)."""
    p = ctx.profile
    lo, hi = p.takeoff_alt_range_m
    d1_m = float(np.hypot(*(first[:2] - home[:2]))) * 1000.0
    bearing = (first[:2] - home[:2]) / (d1_m / 1000.0)
    end = home.copy()
    alt = lo
    for _ in range(4):  # the ground under the end of the climb depends on where it is
        # the safe height as the planner takes it: at least the minimum clearance
        safe = max(uav.safe_height_m, ctx.scenario.limits.min_clearance_m)
        want = safe + TAKEOFF_MARGIN_M + float(ctx.ground(end[0], end[1])) - home[2]
        alt = float(np.clip(want, lo, hi))
        dist_m = climb_distance_m(p, alt, bearing, ctx.wind)
        end = np.array([*(home[:2] + bearing * dist_m / 1000.0), home[2] + alt])
    dist_m = climb_distance_m(p, alt, bearing, ctx.wind)
    if dist_m > TAKEOFF_MAX_FRACTION * d1_m:
        raise MissionBuildError(
            f"{uav.id}: the first waypoint is {d1_m:.0f} m from the start; a "
            f"{p.vehicle_type} takeoff to {alt:.0f} m needs {dist_m:.0f} m of ground "
            f"(at most {TAKEOFF_MAX_FRACTION:.0%} of the first leg)"
        )
    return alt, end


def geometry_items(ctx: BuildContext, uav: UAV, pts: np.ndarray
                    ) -> tuple[list[MissionItemInt], np.ndarray, float]:
    """Items with a placeholder speed and no hold; returns items, home (local), takeoff alt."""
    home = pts[0].copy()
    # on the ground: the terrain height where the written (1e-7 deg) position lies
    lat0, lon0, _ = local_to_geodetic(ctx.origin, home)
    written = geodetic_to_local(ctx.origin, round(lat0[0] * 1e7) / 1e7,
                                round(lon0[0] * 1e7) / 1e7, 0.0)[0]
    home[2] = max(home[2], float(ctx.ground(written[0], written[1])))
    alt_to, end = _takeoff(ctx, uav, home, pts[1])
    local = np.vstack([home, end, pts[1:]])
    lat, lon, amsl = local_to_geodetic(ctx.origin, local)
    p = ctx.profile
    nan = math.nan
    # param4 yaw of the positioned items: NaN ("keep the yaw mode") matters to a PX4
    # multicopter (0 would turn it north); a plane ignores it and ArduPilot does not
    # store it (reads back 0), so planes get 0. The takeoff keeps NaN (QGC writes it).
    yaw = nan if p.vehicle_type == "multirotor" else 0.0
    items = [
        _position_item(0, CMD_NAV_WAYPOINT, FRAME_GLOBAL, lat[0], lon[0], amsl[0],
                       (0.0, 0.0, 0.0, 0.0)),
        _position_item(1, CMD_NAV_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT, lat[1], lon[1], alt_to,
                       (p.takeoff_pitch_deg or 0.0, 0.0, 0.0, nan)),
        MissionItemInt(seq=2, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED,
                       param1=float(SPEED_TYPE_PARAM[p.speed_type]), param2=0.0, param3=-1.0),
    ]
    z = ctx.frame_alt(local[2:], home[2], ctx.frame)
    for k in range(2, local.shape[0]):
        is_target = k == local.shape[0] - 1
        items.append(_position_item(
            len(items), CMD_NAV_WAYPOINT, ctx.frame, lat[k], lon[k], z[k - 2],
            (0.0, ctx.radius_m if is_target else (p.waypoint_acceptance_m or 0.0), 0.0,
             yaw)))
    action = ctx.scenario.mission.end_action
    tgt = local[-1]
    if action == "loiter":
        items.append(_position_item(len(items), CMD_NAV_LOITER_UNLIM, ctx.frame, lat[-1],
                                    lon[-1], z[-1], (0.0, 0.0, p.loiter_radius_m, yaw)))
    elif action == "rtl":
        items.append(MissionItemInt(seq=len(items), frame=FRAME_MISSION,
                                    command=CMD_NAV_RETURN_TO_LAUNCH))
    elif action == "land":
        ground = np.array([[tgt[0], tgt[1], float(ctx.ground(tgt[0], tgt[1]))]])
        items.append(_position_item(len(items), CMD_NAV_LAND, ctx.frame, lat[-1], lon[-1],
                                    ctx.frame_alt(ground, home[2], ctx.frame)[0],
                                    (0.0, 0.0, 0.0, yaw)))
    return items, home, alt_to


def finalise_items(items: list[MissionItemInt], speed_mps: float, loiter_s: float,
                   loiter_radius_m: float, acceptance_radius_m: float,
                   end_loiter_radius_m: float | None = None) -> list[MissionItemInt]:
    """Set the speed and the target's acceptance radius; insert the hold (on a circle
    of loiter_radius_m) after DO_CHANGE_SPEED, at the end of the climb; a final
    NAV_LOITER_UNLIM circles on end_loiter_radius_m (None: as drafted)."""
    target = max(k for k, it in enumerate(items) if it.command == CMD_NAV_WAYPOINT)
    t = items[target]
    items = list(items)
    items[target] = MissionItemInt(seq=t.seq, frame=t.frame, command=t.command,
                                   param1=t.param1, param2=float(acceptance_radius_m),
                                   param3=t.param3, param4=t.param4, x=t.x, y=t.y, z=t.z)
    last = items[-1]
    if end_loiter_radius_m is not None and last.command == CMD_NAV_LOITER_UNLIM:
        items[-1] = MissionItemInt(seq=last.seq, frame=last.frame, command=last.command,
                                   param1=last.param1, param2=last.param2,
                                   param3=float(end_loiter_radius_m), param4=last.param4,
                                   x=last.x, y=last.y, z=last.z)
    out = list(items[:2])
    change = items[2]
    out.append(MissionItemInt(seq=2, frame=change.frame, command=change.command,
                              param1=change.param1, param2=float(speed_mps),
                              param3=change.param3, param4=change.param4))
    rest = items[3:]
    if loiter_s > 0.0:
        to = items[1]
        out.append(MissionItemInt(seq=3, frame=FRAME_GLOBAL_RELATIVE_ALT,
                                  command=CMD_NAV_LOITER_TIME, param1=float(loiter_s),
                                  param2=0.0, param3=loiter_radius_m, param4=0.0,
                                  x=to.x, y=to.y, z=to.z))
    for item in rest:
        out.append(MissionItemInt(seq=len(out), frame=item.frame, command=item.command,
                                  current=item.current, autocontinue=item.autocontinue,
                                  param1=item.param1, param2=item.param2,
                                  param3=item.param3, param4=item.param4,
                                  x=item.x, y=item.y, z=item.z))
    return out
