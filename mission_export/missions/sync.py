"""Synchronisation: the fleet's routes -> T*, each UAV's commanded speed and hold
(the `mission_export.missions` docstring has the rule), and `build_missions`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gcs_planner.result import PlanResult, Point3
from gcs_planner.scenario import UAV, Scenario
from gcs_planner.timing import arrival_window, speed_for_arrival
from gcs_planner.vehicles import VehicleProfile
from mission_export.items import (
    MissionItemInt,
)
from mission_export.missions.build import (
    START_ABOVE_GROUND_NOTE_M,
    BuildContext,
    check_path,
    finalise_items,
    geometry_items,
)
from mission_export.missions.model import (
    MAX_ACCEPTANCE_RADIUS_M,
    MissionBuildError,
    MissionSet,
    Route,
    UAVMission,
    WindowGapError,
)
from mission_export.missions.route import polyline_length_m, route_from_items, track_from_items
from mission_export.smoothing import SmoothingError, smooth_path


def build_missions(scenario: Scenario,
                   paths_km: Mapping[str, Sequence[Point3]] | PlanResult,
                   *, profile: VehicleProfile | None = None) -> MissionSet:
    """Synchronised missions for every UAV of the fleet.

    paths_km: uav id -> [start, P1..Pn, target] local points (PlanResult's waypoints_km);
        a PlanResult itself is accepted too (docs/architecture.md's signature).
    profile: the vehicle profile; default from scenario.mission.vehicle_type.
    Raises MissionBuildError (WindowGapError when the windows do not meet and
    window_gap is "refuse") with the UAV and the numbers.
    """
    if isinstance(paths_km, PlanResult):
        paths_km = {u.id: u.waypoints_km for u in paths_km.uavs}
    ctx = BuildContext(scenario, profile)
    ids = [u.id for u in scenario.fleet]
    missing = [i for i in ids if i not in paths_km]
    extra = [i for i in paths_km if i not in ids]
    if missing or extra:
        raise MissionBuildError(f"paths_km must hold one path per fleet UAV; missing "
                                f"{missing}, not in the fleet {extra}")
    p = ctx.profile
    drafts = []
    cache: dict[tuple[int, int], tuple[float, float]] = {}
    notes: list[str] = []
    for uav in scenario.fleet:
        pts = check_path(uav, paths_km[uav.id])
        above = pts[0, 2] - float(ctx.ground(pts[0, 0], pts[0, 1]))
        if above > START_ABOVE_GROUND_NOTE_M:
            note = (f"{uav.id}: the start is {above:.0f} m above the terrain; home is "
                    "written there, but the vehicle sets home where it arms, and "
                    "relative altitudes follow that home")
            if scenario.mission.altitude_frame == "relative":
                # armed on the ground below the start, it flies `above` m lower than planned
                note += (f" (armed on the ground there, it would fly every waypoint "
                         f"{above:.0f} m lower than planned: prefer altitude_frame \"amsl\")")
            notes.append(note)
        if scenario.mission.smoothing == "spline":
            try:
                pts = smooth_path(ctx.terrain, scenario.bounds, uav, pts,
                                  points_per_leg=scenario.mission.points_per_leg)
            except SmoothingError as exc:
                notes.append(f"{exc}: path kept unsmoothed")
        items, _, _ = geometry_items(ctx, uav, pts)
        drafts.append(_Draft(uav=uav, items=items,
                             route=route_from_items(scenario, items, p, cache)))

    # Acceptance radius: the scenario's, or (fixed wing) the distance flown in
    # `acceptance_time_s` at the UAV's own final ground speed, so that every UAV passes
    # its target point the same time after the "reached" event (integer metres: what
    # ArduPlane stores). The radius depends on the speed, the speed on T*: two passes.
    radii = {d.uav.id: ctx.radius_m for d in drafts}
    sync = _synchronise(scenario, p, drafts, radii)
    if scenario.mission.acceptance_radius_m is None and p.acceptance_time_s is not None:
        radii = {d.uav.id: float(np.clip(round(p.acceptance_time_s * sync.last_ground_mps[
            d.uav.id]), 1.0, MAX_ACCEPTANCE_RADIUS_M)) for d in drafts}
        sync = _synchronise(scenario, p, drafts, radii)

    missions = []
    for d in drafts:
        uid = d.uav.id
        final = finalise_items(d.items, sync.speed_mps[uid], sync.loiter_s[uid], p.loiter_radius_m,
                          radii[uid])
        track, times = track_from_items(scenario, uid, final, p, _xy_cache=cache)
        missions.append(UAVMission(
            uav_id=uid, items=final, speed_mps=sync.speed_mps[uid],
            ground_speed_mps=sync.speed_mps[uid] * sync.ratio[uid],
            arrival_s=times.arrival_s, length_m=polyline_length_m(track.points_km),
            track=track, time_window_s=sync.windows[uid], loiter_s=sync.loiter_s[uid],
            takeoff_alt_m=d.route.takeoff_alt_m, acceptance_radius_m=radii[uid],
            home_alt_amsl_m=final[0].z))

    arrivals = [m.arrival_s for m in missions]
    residual = max(p.residual_s + (p.loiter_radius_m / m.ground_speed_mps
                                   if m.loiter_s > 0 else 0.0) for m in missions)
    return MissionSet(
        missions=missions, arrival_time_s=sync.t_star,
        arrival_spread_s=max(arrivals) - min(arrivals), residual_uncertainty_s=residual,
        loiter_s={m.uav_id: m.loiter_s for m in missions}, common_window_s=sync.common,
        vehicle_type=p.vehicle_type, altitude_frame=scenario.mission.altitude_frame,
        notes=notes + sync.notes)


@dataclass(frozen=True)
class _Draft:
    uav: UAV
    items: list[MissionItemInt]
    route: Route


@dataclass(frozen=True)
class _Sync:
    t_star: float
    common: tuple[float, float] | None
    windows: dict[str, tuple[float, float]]
    ratio: dict[str, float]
    speed_mps: dict[str, float]
    loiter_s: dict[str, float]
    last_ground_mps: dict[str, float]
    notes: list[str]


def _synchronise(scenario: Scenario, p: VehicleProfile, drafts: Sequence[_Draft],
                 radii: Mapping[str, float]) -> _Sync:
    """T*, per-UAV commanded speeds and holds for the given acceptance radii."""
    alt0 = scenario.origin.alt_amsl_m
    windows: dict[str, tuple[float, float]] = {}
    ratios: dict[str, float] = {}
    for d in drafts:
        r = d.route
        windows[d.uav.id], ratios[d.uav.id] = arrival_window(
            r.points_km, d.uav.speed_mps, cruise_start_index=r.cruise_start_index,
            takeoff_alt_m=r.takeoff_alt_m, profile=p, origin_alt_amsl_m=alt0,
            acceptance_radius_m=radii[d.uav.id], hold_s=r.hold_s)
    t_star = max(w[0] for w in windows.values())
    latest = min(w[1] for w in windows.values())
    common = (t_star, latest) if t_star <= latest else None
    notes: list[str] = []
    if common is None:
        slowest = max(drafts, key=lambda d: windows[d.uav.id][0]).uav
        detail = "; ".join(f"{i} arrives by {w[1]:.1f} s at the latest (vmin)"
                           for i, w in windows.items() if w[1] < t_star)
        msg = (f"time windows do not meet: {slowest.id} arrives no earlier than "
               f"{t_star:.1f} s (vmax {slowest.speed_mps[1]} m/s); {detail}")
        if scenario.mission.window_gap == "refuse":
            raise WindowGapError(msg + "; set mission.window_gap to \"loiter\" to hold the "
                                 "early UAVs after takeoff")
        notes.append(msg + "; the early UAVs hold (NAV_LOITER_TIME) after takeoff")

    speeds, loiters, last_ground = {}, {}, {}
    vlo, vhi = p.speed_limits_mps
    for d in drafts:
        uid, r = d.uav.id, d.route
        gap = t_star - windows[uid][1]
        # whole seconds: ArduPilot stores NAV_LOITER_TIME's time as an integer
        loiter = float(math.ceil(gap - 1e-9)) if gap > 1e-9 else 0.0
        hold = r.hold_s.copy()
        hold[r.cruise_start_index] += loiter  # only the sum of holds enters the arrival
        speed = speed_for_arrival(
            r.points_km, t_star, cruise_start_index=r.cruise_start_index,
            takeoff_alt_m=r.takeoff_alt_m, profile=p, origin_alt_amsl_m=alt0,
            acceptance_radius_m=radii[uid], hold_s=hold)
        if not vlo <= speed <= vhi:
            raise MissionBuildError(
                f"{uid}: the synchronised command {speed:.2f} m/s is outside the "
                f"{p.vehicle_type} limits [{vlo}, {vhi}] m/s (scenario speeds "
                f"{list(d.uav.speed_mps)} m/s ground speed, ratio {ratios[uid]:.4f})")
        speeds[uid], loiters[uid] = speed, loiter
        seg = r.points_km[-2:]
        last_ground[uid] = speed * float(p.tas_ratio_at(alt0 + 0.5 * (seg[0, 2] + seg[1, 2])))
    return _Sync(t_star=t_star, common=common, windows=windows, ratio=ratios,
                 speed_mps=speeds, loiter_s=loiters, last_ground_mps=last_ground, notes=notes)


def build_missions_from_plan(scenario: Scenario, plan: PlanResult,
                             *, profile: VehicleProfile | None = None) -> MissionSet:
    """`build_missions` on a PlanResult's paths (its waypoints_km per UAV)."""
    return build_missions(scenario, {u.id: u.waypoints_km for u in plan.uavs}, profile=profile)
