"""Synchronisation: draft the items, schedule the routes they fly with the one
schedule (`gcs_planner.schedule`), write the schedule into the items (`build_missions`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gcs_planner.result import PlanResult, Point3
from gcs_planner.scenario import UAV, Scenario
from gcs_planner.schedule import FleetSchedule, UAVSchedule, circle_radius_m, schedule_fleet
from gcs_planner.vehicles import VehicleProfile, uav_profile
from gcs_planner.wind import Wind, air_speed_for_ground, wind_components, wind_of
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
    MissionBuildError,
    MissionSet,
    Route,
    UAVMission,
    WindowGapError,
)
from mission_export.missions.route import polyline_length_m, route_from_items, track_from_items
from mission_export.smoothing import SmoothingError, smooth_path


@dataclass(frozen=True)
class DraftUAV:
    uav: UAV
    items: list[MissionItemInt]  # geometry only: placeholder speed, no hold
    route: Route  # read back from `items`
    profile: VehicleProfile  # the UAV's own (its `vehicle`) unless one was forced


@dataclass(frozen=True)
class MissionDraft:
    """Every UAV's mission geometry and the route it flies, before the schedule."""

    scenario: Scenario
    profile: VehicleProfile  # the mission's vehicle type's (or the forced one)
    uavs: list[DraftUAV]
    notes: list[str]
    xy_cache: dict[tuple[int, int], tuple[float, float]]

    @property
    def routes(self) -> dict[str, Route]:
        return {d.uav.id: d.route for d in self.uavs}

    @property
    def profiles(self) -> dict[str, VehicleProfile]:
        return {d.uav.id: d.profile for d in self.uavs}


def draft_missions(scenario: Scenario,
                   paths_km: Mapping[str, Sequence[Point3]] | PlanResult,
                   *, profile: VehicleProfile | None = None) -> MissionDraft:
    """The items of every UAV's path (no speed, no hold yet) and the routes they fly.

    paths_km: uav id -> [start, P1..Pn, target] local points (PlanResult's waypoints_km);
        a PlanResult itself is accepted too. profile: one profile forced on every UAV;
        default each UAV's own (its `vehicle`, else the ArduPilot profile of
        scenario.mission.vehicle_type), so a fleet may mix autopilots.
    """
    if isinstance(paths_km, PlanResult):
        paths_km = {u.id: u.waypoints_km for u in paths_km.uavs}
    contexts: dict[int, BuildContext] = {}

    def context_of(uav: UAV | None) -> BuildContext:
        if profile is not None:
            prof = profile
        else:
            prof = uav_profile(uav.vehicle if uav else None, scenario.mission.vehicle_type)
        if id(prof) not in contexts:
            contexts[id(prof)] = BuildContext(scenario, prof)
        return contexts[id(prof)]

    ids = [u.id for u in scenario.fleet]
    missing = [i for i in ids if i not in paths_km]
    extra = [i for i in paths_km if i not in ids]
    if missing or extra:
        raise MissionBuildError(f"paths_km must hold one path per fleet UAV; missing "
                                f"{missing}, not in the fleet {extra}")
    drafts = []
    cache: dict[tuple[int, int], tuple[float, float]] = {}
    notes: list[str] = []
    for uav in scenario.fleet:
        ctx = context_of(uav)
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
        drafts.append(DraftUAV(uav=uav, items=items, profile=ctx.profile,
                               route=route_from_items(scenario, items, ctx.profile, cache)))
    return MissionDraft(scenario=scenario, profile=context_of(None).profile, uavs=drafts,
                        notes=notes, xy_cache=cache)


def schedule_missions(draft: MissionDraft) -> FleetSchedule:
    """The one schedule (`gcs_planner.schedule.schedule_fleet`) on the routes the draft's
    items fly, with the vehicle's profile. The acceptance radius is the scenario's, or
    (fixed wing) the distance flown in `acceptance_time_s` at the UAV's own final
    ground speed, so every UAV passes its target point the same time after the
    "reached" event."""
    scenario = draft.scenario
    profiles = draft.profiles
    return schedule_fleet(
        draft.routes, {u.id: flyable_speed_range(u, profiles[u.id]) for u in scenario.fleet},
        profiles, scenario.origin.alt_amsl_m,
        max_hold_s=dict(zip((u.id for u in scenario.fleet), scenario.hold_limits_s(),
                            strict=True)) if scenario.mission.window_gap == "loiter" else None,
        radius_from_speed=scenario.mission.acceptance_radius_m is None,
        wind=wind_of(scenario))


def flyable_speed_range(uav: UAV, p: VehicleProfile) -> tuple[float, float]:
    """The UAV's speed range, capped at the profile's top speed (`top_speed_mps`: the
    SITL quad flies no faster than 10.2 m/s whatever it is told, the PX4 SIH plane ~13.7
    m/s at full throttle: a faster window would promise arrivals it cannot make; for a
    plane the range is a mean ground speed, its true airspeed in calm air). A range
    wholly above it is refused."""
    vmin, vmax = uav.speed_mps
    top = p.top_speed_mps
    if top is None or vmax <= top:
        return vmin, vmax
    if vmin > top:
        raise MissionBuildError(
            f"{uav.id}: the scenario's speeds {[vmin, vmax]} m/s are all above the "
            f"{p.vehicle_type}'s top speed {top:g} m/s")
    return vmin, top


def _end_loiter_radius(scenario: Scenario, d: DraftUAV, s: UAVSchedule,
                       wind: Wind | None) -> float:
    """The radius of the circle flown at the target after arrival (end action
    "loiter"): as a hold's, at the speed the UAV arrives with."""
    return circle_radius_m(d.profile, s.speed_mps,
                           scenario.origin.alt_amsl_m + float(d.route.points_km[-1][2]), wind)


def finalise_missions(draft: MissionDraft, schedule: FleetSchedule) -> MissionSet:
    """Write `schedule` (speeds, holds, acceptance radii) into the draft's items; every
    figure of the result (arrivals, spread, length, track) is recomputed from the
    items, so it is what the files encode. Raises MissionBuildError (WindowGapError when
    the windows do not meet and window_gap is "refuse") with the UAV and the numbers."""
    scenario = draft.scenario
    notes = list(draft.notes)
    if schedule.gap is not None:
        if scenario.mission.window_gap == "refuse":
            raise WindowGapError(schedule.gap + "; set mission.window_gap to \"loiter\" to "
                                 "hold the early UAVs after takeoff")
        notes.append(schedule.gap + "; the early UAVs hold (NAV_LOITER_TIME) after takeoff")
    wind = wind_of(scenario)
    for d in draft.uavs:
        s, p = schedule.uav(d.uav.id), d.profile
        vlo, vhi = p.speed_limits_mps
        if not vlo <= s.speed_mps <= vhi:
            raise MissionBuildError(
                f"{s.uav_id}: the synchronised command {s.speed_mps:.2f} m/s is outside the "
                f"{p.vehicle_type} limits [{vlo}, {vhi}] m/s ({p.autopilot} profile; scenario "
                f"speeds {list(d.uav.speed_mps)} m/s ground speed, ratio {s.ratio:.4f})")
        if flyable_speed_range(d.uav, p)[1] < d.uav.speed_mps[1]:
            notes.append(f"{d.uav.id}: speeds above the {p.vehicle_type}'s top speed "
                         f"{p.top_speed_mps:g} m/s are not used (scenario vmax "
                         f"{d.uav.speed_mps[1]:g} m/s)")
        if wind is not None and p.speed_type == "ground_speed":
            _check_air_speed(d.uav.id, d.route, s.speed_mps, wind, p)

    missions = []
    residuals = []
    for d in draft.uavs:
        uid = d.uav.id
        s, p = schedule.uav(uid), d.profile
        final = finalise_items(d.items, s.speed_mps, s.hold_s, s.hold_radius_m,
                               s.acceptance_radius_m, _end_loiter_radius(scenario, d, s, wind))
        track, times = track_from_items(scenario, uid, final, p, _xy_cache=draft.xy_cache)
        # a leg at the vertical speed limit: the larger residual of those flights
        residuals.append(p.vertical_limit_residual_s
                         if times.at_vertical_limit and p.vertical_limit_residual_s is not None
                         else p.residual_s)
        missions.append(UAVMission(
            uav_id=uid, items=final, speed_mps=s.speed_mps,
            ground_speed_mps=s.ground_speed_mps,
            arrival_s=times.arrival_s, length_m=polyline_length_m(track.points_km),
            track=track, time_window_s=s.time_window_s, loiter_s=s.hold_s,
            takeoff_alt_m=d.route.takeoff_alt_m, acceptance_radius_m=s.acceptance_radius_m,
            home_alt_amsl_m=final[0].z, autopilot=p.autopilot))

    arrivals = [m.arrival_s for m in missions]
    residual = max(r + (schedule.uav(m.uav_id).hold_radius_m / m.ground_speed_mps
                        if m.loiter_s > 0 else 0.0)
                   for r, m in zip(residuals, missions, strict=True))
    return MissionSet(
        missions=missions, arrival_time_s=schedule.t_star,
        arrival_spread_s=max(arrivals) - min(arrivals), residual_uncertainty_s=residual,
        loiter_s={m.uav_id: m.loiter_s for m in missions},
        common_window_s=schedule.common_window_s,
        vehicle_type=draft.profile.vehicle_type, altitude_frame=scenario.mission.altitude_frame,
        notes=notes)


def _check_air_speed(uid: str, route: Route, speed_mps: float, wind: Wind,
                     p: VehicleProfile) -> None:
    """A multirotor holds its ground speed in wind: the air speed that takes, on its
    fastest segment, must be one it can fly (the profile's top speed; the scenario's
    speeds are ground speeds)."""
    c = route.cruise_start_index
    en = np.diff(route.points_km[c:, :2], axis=0)
    en = en[np.hypot(en[:, 0], en[:, 1]) > 0.0]
    along, cross = wind_components(wind, en)
    air = air_speed_for_ground(speed_mps, along, cross)
    limit = p.top_speed_mps or p.speed_limits_mps[1]
    k = int(np.argmax(air))
    if air[k] > limit + 1e-9:
        raise MissionBuildError(
            f"{uid}: holding {speed_mps:.2f} m/s over the ground into the wind "
            f"({wind.speed_mps:g} m/s from {wind.from_deg:g} deg) takes {air[k]:.2f} m/s "
            f"through the air on cruise segment {k + 1}, above the {limit:g} m/s it can fly")


def build_missions(scenario: Scenario,
                   paths_km: Mapping[str, Sequence[Point3]] | PlanResult,
                   *, profile: VehicleProfile | None = None) -> MissionSet:
    """Synchronised missions for every UAV of the fleet: `draft_missions`, the one
    schedule on their routes (`schedule_missions`), `finalise_missions`.

    paths_km: uav id -> [start, P1..Pn, target] local points (PlanResult's waypoints_km);
        a PlanResult itself is accepted too (docs/architecture.md's signature).
    profile: the vehicle profile; default from scenario.mission.vehicle_type.
    Raises MissionBuildError (WindowGapError when the windows do not meet and
    window_gap is "refuse") with the UAV and the numbers.
    """
    draft = draft_missions(scenario, paths_km, profile=profile)
    return finalise_missions(draft, schedule_missions(draft))


def build_missions_from_plan(scenario: Scenario, plan: PlanResult,
                             *, profile: VehicleProfile | None = None) -> MissionSet:
    """`build_missions` on a PlanResult's paths (its waypoints_km per UAV)."""
    return build_missions(scenario, {u.id: u.waypoints_km for u in plan.uavs}, profile=profile)
