"""The timing model: when a vehicle flying a mission reaches each vertex and the target.

`flight_times` is the model, the one place it is written down; `speed_for_arrival` and
`arrival_window` are its exact inverse and its range over a speed interval, derived from
the same terms so the three cannot drift apart.

Measured on ArduPlane SITL (docs/calibration.md), three planes with speeds set naively to L / T*
arrived 8-9 s apart; with the terms below the same flight arrived 0.9 s apart:
1. Takeoff runs at full throttle whatever the commanded speed: the climb to the takeoff
   altitude takes the profile's measured time (`VehicleProfile.takeoff`), not
   distance / speed. Multirotors climb vertically at `climb_rate_mps`.
2. DO_CHANGE_SPEED holds equivalent airspeed; the ground speed on a segment is the true
   airspeed, `speed_mps * profile.tas_ratio_at(segment mean altitude AMSL)` (no wind).
3. The target counts as reached at its acceptance radius: the arrival is
   `acceptance_radius_m / ground speed` before the time at the target point.
4. Multirotors accelerate to and decelerate from the cruise speed at
   `acceleration_mps2`: each costs `v / (2 a)` against flying at constant speed.
5. Holds (NAV_LOITER_TIME) add their time on the (zero-length) segment that stands for
   them.
6. Corners: a vehicle with a bank limit turns each corner of its cruise on the arc of
   radius R = (v r)^2 / (g tan(bank)) tangent to both legs (v r its true airspeed
   there, gcs_planner.turns), not through the vertex: the arc is shorter than the two
   tangents by R (2 tan(theta/2) - theta), i.e. it arrives earlier by
   v r (2 tan(theta/2) - theta) / (g tan(bank)) per corner, half of it on each leg
   (the vertex time is the arc's middle). Linear in v, so the inverse stays closed-form.
Left out (the residual, `profile.residual_s`): wind, the controller's speed overshoot
after takeoff.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_planner.turns import GRAVITY_MPS2, MIN_LEG_M, corner_tangents
from gcs_planner.vehicles import VehicleProfile

# A corner's cut never takes a leg's time below this share of it (only a turn the
# verification refuses as too tight could come close).
MIN_LEG_TIME_SHARE = 0.1


@dataclass(frozen=True)
class FlightTimes:
    """times_s: (M,) at each vertex from the launch (t = 0); arrival_s: when the target
    (last vertex) is reached at its acceptance radius; ground_speed_mps: (M-1,) per
    segment (0 on takeoff and hold segments, whose time is fixed)."""

    times_s: np.ndarray
    arrival_s: float
    ground_speed_mps: np.ndarray


@dataclass(frozen=True)
class _Terms:
    """arrival(v) = fixed_s + distance_m / v + v * accel_s_per_mps (v = commanded speed);
    accel_s_per_mps is term 4 less term 6 (the corners, corner_s_per_mps)."""

    fixed_s: float
    distance_m: float
    accel_s_per_mps: float
    corner_s_per_mps: float
    cruise_length_m: float
    equivalent_length_m: float  # sum of segment length / tas ratio over the cruise


def _segments(points_km: np.ndarray, origin_alt_amsl_m: float,
              profile: VehicleProfile) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points_km, dtype=np.float64)
    d = np.diff(pts, axis=0)
    length_m = np.sqrt((d[:, 0] * 1000.0) ** 2 + (d[:, 1] * 1000.0) ** 2 + d[:, 2] ** 2)
    mid_alt = origin_alt_amsl_m + 0.5 * (pts[1:, 2] + pts[:-1, 2])
    return length_m, profile.tas_ratio_at(mid_alt)


def _corners(pts: np.ndarray, ratio: np.ndarray, cruise_start_index: int,
             profile: VehicleProfile) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Term 6: per cruise corner, the leg before and after it (segment indices) and the
    time it saves per unit of commanded speed, r (2 tan(theta/2) - theta) / (g tan(bank))
    (r the mean of its legs' true-airspeed ratios). Holds (zero-length legs) are not
    corners."""
    empty = np.zeros(0, dtype=np.intp)
    if profile.bank_limit_deg is None:
        return empty, empty, np.zeros(0)
    c = cruise_start_index
    d = np.diff(pts[:, :2], axis=0) * 1000.0
    g = np.hypot(d[:, 0], d[:, 1])
    legs = np.flatnonzero(g >= MIN_LEG_M)
    legs = legs[legs >= c]
    if legs.size < 2:
        return empty, empty, np.zeros(0)
    tan_half, _ = corner_tangents(d[legs, 0], d[legs, 1], g[legs])
    theta = 2.0 * np.arctan(tan_half)
    r = 0.5 * (ratio[legs[:-1]] + ratio[legs[1:]])
    coef = r * (2.0 * tan_half - theta) / (GRAVITY_MPS2 * math.tan(
        math.radians(profile.bank_limit_deg)))
    return legs[:-1], legs[1:], coef


def _terms(length_m: np.ndarray, ratio: np.ndarray, cruise_start_index: int,
           takeoff_alt_m: float, profile: VehicleProfile, acceptance_radius_m: float,
           hold_s: np.ndarray, corner_s_per_mps: float = 0.0) -> _Terms:
    c = cruise_start_index
    takeoff_s = profile.takeoff(takeoff_alt_m)[0] if c > 0 else 0.0  # c = 0: no takeoff phase
    cruise_len = length_m[c:]
    moving = cruise_len > 0.0
    if not np.any(moving):
        raise ValueError("the route has no cruise segment after the takeoff")
    last = np.flatnonzero(moving)[-1]
    radius = min(acceptance_radius_m, float(cruise_len[last]))
    equivalent = float(np.sum(cruise_len / ratio[c:]))
    accel = profile.acceleration_mps2
    return _Terms(
        fixed_s=takeoff_s + float(np.sum(hold_s)),
        distance_m=equivalent - radius / float(ratio[c:][last]),
        accel_s_per_mps=(0.0 if accel is None else 1.0 / accel) - corner_s_per_mps,
        corner_s_per_mps=corner_s_per_mps,
        cruise_length_m=float(np.sum(cruise_len)),
        equivalent_length_m=equivalent,
    )


def flight_times(
    points_km: np.ndarray,
    *,
    cruise_start_index: int,
    takeoff_alt_m: float,
    speed_mps: float,
    profile: VehicleProfile,
    origin_alt_amsl_m: float,
    acceptance_radius_m: float,
    hold_s: np.ndarray | None = None,
) -> FlightTimes:
    """The timing model (module docstring, terms 1-5).

    points_km: (M, 3) the route as flown, local `[x_km, y_km, z_m]`: home first, the
        takeoff climb up to `cruise_start_index` (0: none, as in the paper's sec. 3.3
        model), the target last.
    takeoff_alt_m: NAV_TAKEOFF altitude above home; speed_mps: the DO_CHANGE_SPEED value
        (airspeed or ground speed, per `profile.speed_type`).
    hold_s: (M-1,) seconds held on each segment (NAV_LOITER_TIME), or None.
    """
    pts = np.asarray(points_km, dtype=np.float64)
    m = pts.shape[0]
    c = cruise_start_index
    if not 0 <= c < m - 1:
        raise ValueError(f"cruise_start_index {c} must lie in [0, {m - 2}] for {m} vertices "
                         "(0: no takeoff phase, the route is cruised from its first vertex)")
    if not speed_mps > 0.0:
        raise ValueError(f"speed_mps must be > 0, got {speed_mps}")
    hold = np.zeros(m - 1) if hold_s is None else np.asarray(hold_s, dtype=np.float64)
    length_m, ratio = _segments(pts, origin_alt_amsl_m, profile)
    before, after, coef = _corners(pts, ratio, c, profile)
    terms = _terms(length_m, ratio, c, takeoff_alt_m, profile, acceptance_radius_m, hold,
                   float(coef.sum()))

    dt = np.zeros(m - 1)
    # 1. takeoff: the measured time, spread over the climb segments by length
    takeoff_s = terms.fixed_s - float(np.sum(hold))
    climb = length_m[:c]
    total_climb = float(np.sum(climb))
    if c > 0:
        dt[:c] = takeoff_s * (climb / total_climb if total_climb > 0 else np.full(c, 1.0 / c))
    # 2. cruise at the true ground speed per segment
    ground = np.zeros(m - 1)
    ground[c:] = speed_mps * ratio[c:]
    dt[c:] = length_m[c:] / ground[c:]
    # 6. corners flown on their arcs: half of each one's saving on each of its legs
    if coef.size:
        cut = np.zeros(m - 1)
        np.add.at(cut, before, 0.5 * speed_mps * coef)
        np.add.at(cut, after, 0.5 * speed_mps * coef)
        dt -= np.minimum(cut, (1.0 - MIN_LEG_TIME_SHARE) * dt)
    # 4. acceleration after the takeoff and deceleration before the target
    moving = np.flatnonzero(length_m[c:] > 0.0) + c
    half_accel = 0.5 * speed_mps * (terms.accel_s_per_mps + terms.corner_s_per_mps)
    dt[moving[0]] += half_accel
    dt[moving[-1]] += half_accel
    # 5. holds
    dt += hold
    ground[hold > 0.0] = 0.0
    times = np.concatenate([[0.0], np.cumsum(dt)])
    # 3. reached at the acceptance radius
    last = moving[-1]
    radius = min(acceptance_radius_m, float(length_m[last]))
    arrival = float(times[-1] - radius / ground[last])
    return FlightTimes(times_s=times, arrival_s=arrival, ground_speed_mps=ground)


def _route_terms(points_km: np.ndarray, cruise_start_index: int, takeoff_alt_m: float,
                 profile: VehicleProfile, origin_alt_amsl_m: float,
                 acceptance_radius_m: float, hold_s: np.ndarray | None) -> _Terms:
    pts = np.asarray(points_km, dtype=np.float64)
    hold = np.zeros(pts.shape[0] - 1) if hold_s is None else np.asarray(hold_s, dtype=float)
    length_m, ratio = _segments(pts, origin_alt_amsl_m, profile)
    coef = _corners(pts, ratio, cruise_start_index, profile)[2]
    return _terms(length_m, ratio, cruise_start_index, takeoff_alt_m, profile,
                  acceptance_radius_m, hold, float(coef.sum()))


def _arrival(terms: _Terms, speed_mps: float) -> float:
    return terms.fixed_s + terms.distance_m / speed_mps + speed_mps * terms.accel_s_per_mps


def speed_for_arrival(
    points_km: np.ndarray,
    arrival_s: float,
    *,
    cruise_start_index: int,
    takeoff_alt_m: float,
    profile: VehicleProfile,
    origin_alt_amsl_m: float,
    acceptance_radius_m: float,
    hold_s: np.ndarray | None = None,
) -> float:
    """The commanded speed with which `flight_times(...).arrival_s == arrival_s`.

    arrival(v) = fixed + D / v + v A, A = 1 / a - (the corners' saving per m/s) (terms of
    `flight_times`); for A > 0 the slower root is the one on the branch where a higher
    speed arrives earlier; for A < 0 arrival(v) decreases everywhere and the same
    formula gives its one positive root. Raises ValueError when no speed reaches the
    target by `arrival_s`.
    """
    t = _route_terms(points_km, cruise_start_index, takeoff_alt_m, profile,
                     origin_alt_amsl_m, acceptance_radius_m, hold_s)
    budget = arrival_s - t.fixed_s
    if budget <= 0.0:
        raise ValueError(f"arrival at {arrival_s:.1f} s is before the takeoff and holds end "
                         f"({t.fixed_s:.1f} s)")
    disc = budget * budget - 4.0 * t.accel_s_per_mps * t.distance_m
    if disc < 0.0:
        raise ValueError(f"no speed reaches the target by {arrival_s:.1f} s (acceleration "
                         f"{1.0 / t.accel_s_per_mps} m/s^2)")
    # (budget - sqrt(disc)) / (2 A) written without the cancellation (A may be ~0 or < 0)
    return 2.0 * t.distance_m / (budget + math.sqrt(disc))


def arrival_window(
    points_km: np.ndarray,
    ground_speed_range_mps: tuple[float, float],
    *,
    cruise_start_index: int,
    takeoff_alt_m: float,
    profile: VehicleProfile,
    origin_alt_amsl_m: float,
    acceptance_radius_m: float,
    hold_s: np.ndarray | None = None,
) -> tuple[tuple[float, float], float]:
    """The arrival window `[earliest, latest]` for a mean cruise ground speed within
    `ground_speed_range_mps` (the scenario's speed range, sec. 3.3's `[L/vmax, L/vmin]` with
    the timing model), and the ratio ground speed / commanded speed averaged over the
    cruise (to turn a wanted ground speed into the command)."""
    t = _route_terms(points_km, cruise_start_index, takeoff_alt_m, profile,
                     origin_alt_amsl_m, acceptance_radius_m, hold_s)
    ratio = t.cruise_length_m / t.equivalent_length_m
    vmin, vmax = ground_speed_range_mps
    return (_arrival(t, vmax / ratio), _arrival(t, vmin / ratio)), ratio
