"""The one schedule: when each vehicle is where, and the fleet's common arrival time T*.

Everything that says "when" comes from here, through an interface that knows no MAVLink
(a `Route` and a `VehicleProfile` in, times out):
- `route_times(route, speed, profile, origin_alt)`: the timing model (`gcs_planner.timing`,
  takeoff, cruise at true airspeed, acceleration, holds, acceptance radius) on one route.
- `schedule_fleet(routes, ...)`: T*, and per UAV the commanded speed, the hold at the end
  of the climb and the acceptance radius (`FleetSchedule`).

The planner (`gcs_planner.planner.solve`) schedules its own polylines with the paper's
point-mass profile (sec. 3.3: v_i = L_i / T*); the mission export
(`mission_export.missions`) schedules the routes its items fly with the vehicle's profile
and writes that schedule into the items; the pipeline reports the same `FleetSchedule`.

The rule (docs/model.md, "Common arrival time"; docs/missions.md, "Synchronisation"):
each UAV's arrival window for its speed range comes from the timing model on its route;
T* is the earliest time in the windows' intersection; each UAV's speed solves
arrival(v) = T*. Where the windows do not meet, T* is the latest earliest arrival and
the early UAVs fly their slowest speed and, when holds are allowed, hold the rest (whole
seconds) at the end of the climb.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from gcs_planner.result import FlightTrack
from gcs_planner.timing import FlightTimes, arrival_window, flight_times, speed_for_arrival
from gcs_planner.turns import hold_radius_m
from gcs_planner.vehicles import VehicleProfile
from gcs_planner.wind import Wind

# Holds are whole seconds: ArduPilot stores NAV_LOITER_TIME's time as an integer.
HOLD_STEP_S = 1.0
# ArduPlane packs NAV_WAYPOINT's acceptance radius into one byte of whole metres.
MAX_ACCEPTANCE_RADIUS_M = 255.0


@dataclass(frozen=True)
class Route:
    """A route as flown, MAVLink-free.

    points_km: (M, 3) local `[x_km, y_km, z_m]`, home first, the target last.
    cruise_start_index: the vertex where the takeoff (fixed time, from the profile) ends;
        0 means no takeoff phase (the paper's model: cruised from the first vertex).
    hold_s: (M-1,) seconds held on each segment (a hold is a zero-length segment).
    takeoff_alt_m: the takeoff altitude above home.
    acceptance_radius_m: the target counts as reached this far before it.
    climb_end_index: where clearance requirements start (the verification's
        cruise_start_index); None means cruise_start_index.
    hold_point_km: (3,) where a hold is flown, on the segment into vertex
        `checked_from_index`; None: at that vertex itself (the export's end of climb).
    """

    points_km: np.ndarray
    cruise_start_index: int
    hold_s: np.ndarray
    takeoff_alt_m: float
    acceptance_radius_m: float
    climb_end_index: int | None = None
    hold_point_km: np.ndarray | None = None

    @property
    def checked_from_index(self) -> int:
        return self.cruise_start_index if self.climb_end_index is None else self.climb_end_index


def route_times(route: Route, speed_mps: float, profile: VehicleProfile,
                origin_alt_amsl_m: float, wind: Wind | None = None) -> FlightTimes:
    """When the vehicle flying `route` at the commanded `speed_mps` (in `wind`, None:
    calm) is at each vertex."""
    return flight_times(route.points_km, cruise_start_index=route.cruise_start_index,
                        takeoff_alt_m=route.takeoff_alt_m, speed_mps=speed_mps,
                        profile=profile, origin_alt_amsl_m=origin_alt_amsl_m,
                        acceptance_radius_m=route.acceptance_radius_m, hold_s=route.hold_s,
                        wind=wind)


@dataclass(frozen=True)
class UAVSchedule:
    """One UAV's part of the schedule.

    speed_mps: the commanded speed (airspeed or ground speed, per the profile's
    speed_type). ratio: mean cruise ground speed / command. hold_s: seconds held at
    the end of the climb (0 when the windows meet). hold_radius_m: the circle a fixed
    wing holds on there (`turns.hold_radius_m` at its true airspeed and the wind; 0
    without a hold, or for a vehicle that holds on the spot). route: with that hold and
    the acceptance radius in it. times: the timing model on `route` at `speed_mps`.
    """

    uav_id: str
    speed_mps: float
    ratio: float
    time_window_s: tuple[float, float]
    hold_s: float
    acceptance_radius_m: float
    final_ground_speed_mps: float
    route: Route
    times: FlightTimes
    hold_radius_m: float = 0.0

    @property
    def arrival_s(self) -> float:
        return self.times.arrival_s

    @property
    def ground_speed_mps(self) -> float:
        return self.speed_mps * self.ratio

    def track(self) -> FlightTrack:
        return FlightTrack(uav_id=self.uav_id, points_km=self.route.points_km,
                           times_s=self.times.times_s,
                           cruise_start_index=self.route.checked_from_index,
                           ground_speed_mps=self.times.ground_speed_mps)


@dataclass(frozen=True)
class FleetSchedule:
    """T*, the windows' intersection (None when they do not meet, `gap` then says why)
    and each UAV's schedule, in fleet order."""

    t_star: float
    common_window_s: tuple[float, float] | None
    uavs: tuple[UAVSchedule, ...]
    gap: str | None = None

    def uav(self, uav_id: str) -> UAVSchedule:
        for u in self.uavs:
            if u.uav_id == uav_id:
                return u
        raise KeyError(uav_id)

    @property
    def arrival_spread_s(self) -> float:
        arrivals = [u.arrival_s for u in self.uavs]
        return max(arrivals) - min(arrivals)


def common_arrival_time(lo_s: np.ndarray, hi_s: np.ndarray
                        ) -> tuple[float, tuple[float, float] | None]:
    """T* and the intersection of the windows [lo, hi] (U,) (None if empty).

    T* is the earliest time in the intersection: the slowest-to-arrive UAV flies at its
    vmax. With no intersection it is the same earliest time the slowest UAV can make
    (the others then fly at their minimum speed and arrive early, or hold).
    """
    start, end = float(np.max(lo_s)), float(np.min(hi_s))
    return start, ((start, end) if start <= end else None)


def schedule_fleet(routes: Mapping[str, Route], speed_ranges_mps: Mapping[str, tuple[float, float]],
                   profile: VehicleProfile | Mapping[str, VehicleProfile],
                   origin_alt_amsl_m: float, *,
                   max_hold_s: Mapping[str, float] | None = None,
                   hold_step_s: float = HOLD_STEP_S,
                   radius_from_speed: bool = False,
                   wind: Wind | None = None) -> FleetSchedule:
    """The fleet's schedule (module docstring's rule).

    routes: uav id -> its route (fleet order); speed_ranges_mps: uav id -> the
    scenario's mean ground speed range [vmin, vmax]. profile: the vehicle profile, or
    uav id -> its own (a fleet mixing autopilots: each UAV timed by its profile).
    max_hold_s: uav id -> the longest hold it may fly to meet T* (None or missing: no
    limit; 0: it arrives early);
    hold_step_s: holds are whole multiples of it, rounded up (0: any length). A hold
    is a repeated vertex at the end of the climb (`Route.checked_from_index`: the
    export's end of the climb, the planner's P1). radius_from_speed: each
    UAV's acceptance radius becomes the distance it flies in `profile.acceptance_time_s`
    at its own final ground speed (whole metres, 1..MAX_ACCEPTANCE_RADIUS_M), so the
    fleet reaches the radius and passes the target points in step; the radius depends
    on the speed and the speed on T*: two passes. wind: a constant wind (None: calm).
    """
    caps = {uid: math.inf if max_hold_s is None else float(max_hold_s.get(uid, math.inf))
            for uid in routes}
    radii = {uid: r.acceptance_radius_m for uid, r in routes.items()}
    schedule = _schedule(routes, speed_ranges_mps, profile, origin_alt_amsl_m, radii, caps,
                         hold_step_s, wind)
    timed = {u.uav_id: _profile(profile, u.uav_id).acceptance_time_s for u in schedule.uavs}
    if radius_from_speed and any(t is not None for t in timed.values()):
        radii = {u.uav_id: radii[u.uav_id] if timed[u.uav_id] is None
                 else float(np.clip(round(timed[u.uav_id] * u.final_ground_speed_mps),
                                    1.0, MAX_ACCEPTANCE_RADIUS_M))
                 for u in schedule.uavs}
        schedule = _schedule(routes, speed_ranges_mps, profile, origin_alt_amsl_m, radii, caps,
                             hold_step_s, wind)
    return schedule


def _profile(profile: VehicleProfile | Mapping[str, VehicleProfile],
             uav_id: str) -> VehicleProfile:
    return profile if isinstance(profile, VehicleProfile) else profile[uav_id]


def _schedule(routes: Mapping[str, Route], speed_ranges_mps: Mapping[str, tuple[float, float]],
              profiles: VehicleProfile | Mapping[str, VehicleProfile], alt0: float,
              radii: Mapping[str, float], caps: Mapping[str, float],
              step_s: float, wind: Wind | None = None) -> FleetSchedule:
    windows: dict[str, tuple[float, float]] = {}
    ratios: dict[str, float] = {}
    for uid, r in routes.items():
        profile = _profile(profiles, uid)
        windows[uid], ratios[uid] = arrival_window(
            r.points_km, speed_ranges_mps[uid], cruise_start_index=r.cruise_start_index,
            takeoff_alt_m=r.takeoff_alt_m, profile=profile, origin_alt_amsl_m=alt0,
            acceptance_radius_m=radii[uid], hold_s=r.hold_s, wind=wind)
    lo = np.array([w[0] for w in windows.values()])
    hi = np.array([w[1] for w in windows.values()])
    t_star, common = common_arrival_time(lo, hi)
    gap = None
    if common is None:
        slowest = max(windows, key=lambda uid: windows[uid][0])
        detail = "; ".join(f"{i} arrives by {w[1]:.1f} s at the latest (vmin)"
                           for i, w in windows.items() if w[1] < t_star)
        gap = (f"time windows do not meet: {slowest} arrives no earlier than "
               f"{t_star:.1f} s (vmax {speed_ranges_mps[slowest][1]} m/s); {detail}")

    uavs = []
    for uid, r in routes.items():
        profile = _profile(profiles, uid)
        late = windows[uid][1]
        gap_s = t_star - late
        hold_s = 0.0
        if gap_s > 1e-9 and caps[uid] > 0.0:
            whole = math.ceil(gap_s / step_s - 1e-9) * step_s if step_s > 0.0 else gap_s
            hold_s = float(min(whole, caps[uid]))
        hold = r.hold_s.copy()
        c = r.cruise_start_index
        hold[c] += hold_s  # only the sum of holds enters the arrival
        # a UAV that cannot make T* (its hold capped) flies its slowest and arrives early
        target = t_star if late + hold_s >= t_star else late + hold_s
        try:
            speed = speed_for_arrival(
                r.points_km, target, cruise_start_index=c, takeoff_alt_m=r.takeoff_alt_m,
                profile=profile, origin_alt_amsl_m=alt0, acceptance_radius_m=radii[uid],
                hold_s=hold, wind=wind)
        except ValueError:
            if hold_s <= 0.0:
                raise
            # its hold (whole seconds, rounded up from its arrival at vmin) overshoots
            # T* by a fraction no speed can take back (legs at their vertical speed
            # limit take the same time at any speed): it flies vmin and arrives less
            # than a hold step late
            speed = speed_ranges_mps[uid][0] / ratios[uid]
        # within the scenario's range as a mean ground speed (solving for T* in floating
        # point may land an ulp outside it)
        vmin, vmax = speed_ranges_mps[uid]
        speed = min(max(speed, vmin / ratios[uid]), vmax / ratios[uid])
        route = with_hold(replace(r, acceptance_radius_m=radii[uid]), hold_s)
        times = route_times(route, speed, profile, alt0, wind)
        uavs.append(UAVSchedule(
            uav_id=uid, speed_mps=speed, ratio=ratios[uid], time_window_s=windows[uid],
            hold_s=hold_s, acceptance_radius_m=radii[uid],
            final_ground_speed_mps=float(times.ground_speed_mps[-1]), route=route,
            times=times, hold_radius_m=_hold_radius(r, hold_s, speed, profile, alt0, wind)))
    return FleetSchedule(t_star=t_star, common_window_s=common, uavs=tuple(uavs), gap=gap)


def _hold_radius(route: Route, hold_s: float, speed_mps: float, profile: VehicleProfile,
                 alt0: float, wind: Wind | None) -> float:
    """The circle of a hold at the end of `route`'s climb, flown at the command
    speed_mps (its true airspeed at the hold's altitude): `turns.hold_radius_m`."""
    if hold_s <= 0.0:
        return 0.0
    at = route.points_km[route.checked_from_index] if route.hold_point_km is None \
        else route.hold_point_km
    return circle_radius_m(profile, speed_mps, alt0 + float(at[2]), wind)


def circle_radius_m(profile: VehicleProfile, speed_mps: float, alt_amsl_m: float,
                    wind: Wind | None) -> float:
    """The radius of a circle (a hold, the final loiter) flown at the command speed_mps
    at alt_amsl_m: `turns.hold_radius_m` at its true airspeed there and the wind."""
    tas = speed_mps * float(profile.tas_ratio_at(alt_amsl_m))
    return hold_radius_m(tas, profile.bank_limit_deg, profile.loiter_radius_m,
                         0.0 if wind is None else wind.speed_mps)


def with_hold(route: Route, hold_s: float) -> Route:
    """`route` holding `hold_s` at the end of its climb: a repeated vertex there, the
    hold on the zero-length segment between the two (as the export's NAV_LOITER_TIME
    reads back)."""
    if hold_s <= 0.0:
        return route
    k = route.checked_from_index
    c = route.cruise_start_index
    if route.hold_point_km is None:
        # at vertex k: [.., v_k, v_k, ..], the hold on the segment between the two
        points = np.insert(route.points_km, k, route.points_km[k], axis=0)
        hold = np.insert(route.hold_s, k, hold_s)
        return replace(route, points_km=points, hold_s=hold,
                       cruise_start_index=c + 1 if c > k else c)
    # at a point p of the segment into vertex k: [.., p, p, v_k, ..]
    p = route.hold_point_km
    points = np.insert(route.points_km, k, [p, p], axis=0)
    hold = np.insert(route.hold_s, k, [hold_s, 0.0])
    return replace(route, points_km=points, hold_s=hold, hold_point_km=None,
                   cruise_start_index=c + 2 if c >= k else c,
                   climb_end_index=k + 2)
