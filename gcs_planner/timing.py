"""The timing model: when a vehicle flying a mission reaches each vertex and the target.

`flight_times` is the model, the one place it is written down; `speed_for_arrival` and
`arrival_window` are its exact inverse and its range over a speed interval, derived from
the same terms so the three cannot drift apart.

Physics where it is known, measurement where it is not (constants in
`gcs_planner.vehicles`, their data and method in docs/calibration.md):
1. Takeoff (measured): a plane climbs at full throttle whatever the commanded speed, so
   the climb to the takeoff altitude takes the profile's measured time over its measured
   ground distance (`VehicleProfile.takeoff`); a multirotor climbs vertically,
   `takeoff_delay_s + alt / climb_rate_mps`.
2. Cruise (physics): a plane's command is an equivalent airspeed; its true airspeed on
   a segment is `command * profile.tas_ratio_at(segment mean altitude AMSL)` (the ISA
   density ratio, `gcs_planner.atmosphere`), and the ground speed along the segment
   follows from the wind triangle (`gcs_planner.wind`). A multirotor's command is its
   ground speed, wind or not; with `profile.horizontal_speed` (ArduCopter) the
   horizontal one: a leg takes max(horizontal length / v, climb / climb_rate_mps,
   descent / descent_rate_mps).
3. The target counts as reached at its acceptance radius: the arrival is
   `acceptance_radius_m / ground speed` before the time at the target point.
4. Speed changes (measured): a plane leaves the climb at `climb_out_speed_mps` and
   settles on the command with time constant `speed_settle_s`, gaining (or losing)
   `speed_settle_s * (climb_out - command)` of air distance; a multirotor accelerates
   from the hover and stops at the target, `start_stop_s + v / acceleration_mps2` in all,
   and loses `corner_s_per_rad_mps (theta - corner_free_rad) (v - corner_free_speed_mps)`
   at each corner sharper than the free angle.
5. Holds (NAV_LOITER_TIME) add their time on the (zero-length) segment that stands for
   them.
6. Corners (physics): a vehicle with a bank limit turns each corner of its cruise on the
   arc of radius R = (v r)^2 / (g tan(bank)) tangent to both legs (v r its true airspeed
   there, gcs_planner.turns), not through the vertex: the arc is shorter than the two
   tangents by R (2 tan(theta/2) - theta), i.e. it arrives earlier by
   v r (2 tan(theta/2) - theta) / (g tan(bank)) per corner, half of it on each leg
   (the vertex time is the arc's middle). Linear in v, so the calm-air inverse stays
   closed-form. (In wind the saving is taken at the true airspeed, not the ground speed.)
7. Corner speed caps (PX4 multicopter, the autopilot's documented trajectory): at each
   cruise vertex where the heading changes by theta the vehicle slows to
   v_c = sqrt(a r cot(theta / 2)) (`vehicles.px4_corner_speed_mps`: a = MPC_XY_TRAJ_P *
   MPC_ACC_HOR, r the acceptance radius) and loses `corner_cap_s_per_mps` * (g - v_c) s
   when its ground speed g there is above v_c (measured), half before the vertex and half
   after. Piecewise linear in the speed: the inverse stays closed-form piece by piece.
Left out (the residual, `profile.residual_s`): the climb's small change with altitude
AMSL and with wind during the ground roll, gusts, wind varying with height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_planner.turns import GRAVITY_MPS2, MIN_LEG_M, corner_tangents
from gcs_planner.vehicles import VehicleProfile, px4_corner_speed_mps
from gcs_planner.wind import Wind, WindError, ground_speed, wind_components

# speed_for_arrival with wind solves arrival(v) = T by bisection to this relative width
_SOLVE_REL_TOL = 1e-13
# A corner's cut never takes a leg's time below this share of it (only a turn the
# verification refuses as too tight could come close).
MIN_LEG_TIME_SHARE = 0.1


@dataclass(frozen=True)
class FlightTimes:
    """times_s: (M,) at each vertex from the launch (t = 0); arrival_s: when the target
    (last vertex) is reached at its acceptance radius; ground_speed_mps: (M-1,) per
    segment (0 on takeoff and hold segments, whose time is fixed); at_vertical_limit:
    some cruise leg is flown at the profile's vertical speed limit (term 2)."""

    times_s: np.ndarray
    arrival_s: float
    ground_speed_mps: np.ndarray
    at_vertical_limit: bool = False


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


class _Route:
    """The speed-independent part of the model for one route."""

    def __init__(self, points_km: np.ndarray, cruise_start_index: int, takeoff_alt_m: float,
                 profile: VehicleProfile, origin_alt_amsl_m: float,
                 acceptance_radius_m: float, hold_s: np.ndarray | None,
                 wind: Wind | None) -> None:
        pts = np.asarray(points_km, dtype=np.float64)
        m = pts.shape[0]
        c = cruise_start_index
        if not 0 <= c < m - 1:
            raise ValueError(f"cruise_start_index {c} must lie in [0, {m - 2}] for {m} vertices "
                             "(0: no takeoff phase, the route is cruised from its first vertex)")
        d = np.diff(pts, axis=0)
        self.en_m = d[:, :2] * 1000.0
        self.length_m = np.sqrt(self.en_m[:, 0] ** 2 + self.en_m[:, 1] ** 2 + d[:, 2] ** 2)
        self.ratio = np.asarray(profile.tas_ratio_at(
            origin_alt_amsl_m + 0.5 * (pts[1:, 2] + pts[:-1, 2])), dtype=np.float64)
        self.hold = np.zeros(m - 1) if hold_s is None else np.asarray(hold_s, dtype=np.float64)
        self.c = c
        self.profile = profile
        moving = np.flatnonzero(self.length_m[c:] > 0.0) + c
        if moving.size == 0:
            raise ValueError("the route has no cruise segment after the takeoff")
        self.moving = moving
        self.first, self.last = int(moving[0]), int(moving[-1])
        self.radius_m = min(acceptance_radius_m, float(self.length_m[self.last]))
        # c = 0: no takeoff phase (the paper's sec. 3.3 model)
        self.takeoff_s = profile.takeoff(takeoff_alt_m)[0] if c > 0 else 0.0
        # a plane flies through the air mass: the wind changes its ground speed
        self.windy = (wind is not None and wind.speed_mps > 0.0
                      and profile.speed_type == "airspeed")
        if self.windy:
            along, cross = wind_components(wind, self.en_m)
            # the wind acts on the horizontal motion; a climbing segment's length is
            # scaled by the ratio of its horizontal to its 3-D length
            self.along, self.cross = along, cross
        else:
            self.along = self.cross = np.zeros(m - 1)
        self.horizontal = np.hypot(self.en_m[:, 0], self.en_m[:, 1])
        # term 6, banked turns: the legs around each corner and its saving per m/s
        self.arc_before, self.arc_after, self.arc_coef = _corners(pts, self.ratio, c, profile)
        # term 4, multirotor corners: the heading change at each vertex between moving
        # cruise segments beyond the free angle, charged to the segment after it
        self.corner_rad = np.zeros(m - 1)
        if profile.corner_s_per_rad_mps > 0.0:
            flying = moving[self.horizontal[moving] > 0.0]
            for a, b in zip(flying[:-1], flying[1:], strict=True):
                u, w = self.en_m[a], self.en_m[b]
                cos = float(np.dot(u, w) / (self.horizontal[a] * self.horizontal[b]))
                self.corner_rad[b] = max(math.acos(min(1.0, max(-1.0, cos)))
                                         - profile.corner_free_rad, 0.0)
        # term 2, a multirotor holding its horizontal speed: the time a leg's height
        # change takes at the vertical speed limits (0 without them)
        self.vertical_s = np.zeros(m - 1)
        if profile.horizontal_speed:
            dz = d[:, 2]
            down = profile.descent_rate_mps or math.inf
            self.vertical_s = np.where(dz > 0.0, dz / profile.climb_rate_mps, -dz / down)
        # term 7, corner speed caps: per cruise corner the legs around it, its cap, and the
        # true-airspeed ratio there (calm-air ground speed per unit command)
        self.cap_before, self.cap_after = [], []
        self.cap_mps, self.cap_ratio = [], []
        if profile.corner_cap_s_per_mps > 0.0:
            flying = moving[self.horizontal[moving] > 0.0]
            for a, b in zip(flying[:-1], flying[1:], strict=True):
                u, w = self.en_m[a], self.en_m[b]
                cos = float(np.dot(u, w) / (self.horizontal[a] * self.horizontal[b]))
                cap = px4_corner_speed_mps(math.acos(min(1.0, max(-1.0, cos))), profile)
                if math.isfinite(cap):
                    self.cap_before.append(int(a))
                    self.cap_after.append(int(b))
                    self.cap_mps.append(cap)
                    self.cap_ratio.append(0.5 * float(self.ratio[a] + self.ratio[b]))

    def ground(self, v: float) -> np.ndarray:
        """Ground speed along each segment (3-D, along the segment) at command v."""
        tas = v * self.ratio
        if self.profile.horizontal_speed:  # the command is horizontal; then the vertical limit
            t = np.maximum(self.horizontal / tas, self.vertical_s)
            return np.divide(self.length_m, t, out=tas.copy(), where=t > 0.0)
        if not self.windy:
            return tas
        seg = self.c + np.arange(self.length_m.size - self.c)
        g = np.zeros_like(tas)
        cos_climb = np.divide(self.horizontal, self.length_m, out=np.ones_like(tas),
                              where=self.length_m > 0.0)
        # horizontal true airspeed, wind triangle, back to speed along the 3-D segment
        try:
            gh = ground_speed(tas[seg] * cos_climb[seg], self.along[seg], self.cross[seg])
        except WindError as exc:
            raise ValueError(f"at command {v:.2f} m/s: {exc}") from None
        g[seg] = gh / cos_climb[seg]
        return g

    def settle_s(self, v: float, g_first: float) -> float:
        """Term 4, plane: time saved by the faster climb-out (air distance gained over
        the ground speed it is flown at); multirotor: start and stop."""
        p = self.profile
        if p.acceleration_mps2 is not None:
            return p.start_stop_s + v / p.acceleration_mps2
        if p.speed_settle_s == 0.0:
            return 0.0
        gained_air_m = (p.speed_settle_s * (p.climb_out_speed_mps - v)
                        * float(self.ratio[self.first]))
        return -gained_air_m / g_first

    def dt(self, v: float) -> tuple[np.ndarray, np.ndarray]:
        """(per-segment durations, per-segment ground speeds) at command v."""
        m1 = self.length_m.size
        c = self.c
        dt = np.zeros(m1)
        climb = self.length_m[:c]
        total = float(np.sum(climb))
        if c > 0:
            dt[:c] = self.takeoff_s * (climb / total if total > 0 else np.full(c, 1.0 / c))
        g = np.zeros(m1)
        g[c:] = self.ground(v)[c:]
        cruise = np.zeros(m1 - c)
        nz = self.length_m[c:] > 0.0
        cruise[nz] = self.length_m[c:][nz] / g[c:][nz]
        dt[c:] = cruise
        if self.arc_coef.size:  # 6. corners on their arcs: half the saving on each leg
            cut = np.zeros(m1)
            np.add.at(cut, self.arc_before, 0.5 * v * self.arc_coef)
            np.add.at(cut, self.arc_after, 0.5 * v * self.arc_coef)
            dt -= np.minimum(cut, (1.0 - MIN_LEG_TIME_SHARE) * dt)
        extra = self.settle_s(v, float(g[self.first]))
        if self.profile.acceleration_mps2 is not None:  # start and stop, half each
            dt[self.first] += 0.5 * extra
            dt[self.last] += 0.5 * extra
        else:
            dt[self.first] += extra
        dt += self.corner_loss_per_rad(v) * self.corner_rad
        for a, b, cap, r in zip(self.cap_before, self.cap_after, self.cap_mps, self.cap_ratio,
                                strict=True):
            lost = self.profile.corner_cap_s_per_mps * max(v * r - cap, 0.0)
            dt[a] += 0.5 * lost
            dt[b] += 0.5 * lost
        dt += self.hold
        g[self.hold > 0.0] = 0.0
        return dt, g

    def corner_loss_per_rad(self, v: float) -> float:
        p = self.profile
        return p.corner_s_per_rad_mps * max(v - p.corner_free_speed_mps, 0.0)

    def arrival(self, v: float) -> float:
        dt, g = self.dt(v)
        return float(np.sum(dt) - self.radius_m / g[self.last])

    def cap_speeds(self) -> list[float]:
        """The commands at which a corner's cap starts to bind (term 7), increasing."""
        return sorted(cap / r for cap, r in zip(self.cap_mps, self.cap_ratio, strict=True))

    def closed_form(self, corners: bool = True, vertical: np.ndarray | None = None,
                    capped_above: float = math.inf) -> tuple[float, float, float] | None:
        """(A, B, C) with arrival(v) = A + B / v + C v, when the model has that form
        (no wind on a plane; multirotor corners counted as for v above their free
        speed, or not at all; for a horizontal-speed profile, the segments flagged in
        `vertical` (M-1,) at their vertical speed limit, the others at v; corner caps
        (term 7) counted for commands above `capped_above`, i.e. the corners whose cap
        binds there); None otherwise."""
        if self.windy:
            return None
        a_cap = c_cap = 0.0
        k_cap = self.profile.corner_cap_s_per_mps
        for cap, r in zip(self.cap_mps, self.cap_ratio, strict=True):
            if cap / r < capped_above:  # binding: k (v r - cap)
                a_cap -= k_cap * cap
                c_cap += k_cap * r
        p = self.profile
        c = self.c
        a = self.takeoff_s + float(np.sum(self.hold))
        if p.horizontal_speed:
            at_limit = np.zeros(self.length_m.size, dtype=bool) if vertical is None \
                else vertical
            free = ~at_limit[c:]
            equivalent = float(np.sum((self.horizontal[c:] / self.ratio[c:])[free]))
            a += float(np.sum(self.vertical_s[c:][~free]))
            last = self.last
            share = self.radius_m / self.length_m[last]  # of the last segment's time
            if at_limit[last]:
                a -= share * float(self.vertical_s[last])
                b = equivalent
            else:
                b = equivalent - share * float(self.horizontal[last] / self.ratio[last])
        else:
            cruise = self.length_m[c:]
            equivalent = float(np.sum(cruise / self.ratio[c:]))
            b = equivalent - self.radius_m / float(self.ratio[self.last])
        arcs = float(np.sum(self.arc_coef))
        if p.acceleration_mps2 is not None:
            k = p.corner_s_per_rad_mps * float(np.sum(self.corner_rad)) if corners else 0.0
            if not self.cap_mps:
                return (a + p.start_stop_s - k * p.corner_free_speed_mps, b,
                        1.0 / p.acceleration_mps2 + k - arcs)
            return (a + p.start_stop_s - k * p.corner_free_speed_mps + a_cap, b,
                    1.0 / p.acceleration_mps2 + k - arcs + c_cap)
        # -T_s (v_c - v) / v = T_s - T_s v_c / v
        return a + p.speed_settle_s, b - p.speed_settle_s * p.climb_out_speed_mps, -arcs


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
    wind: Wind | None = None,
) -> FlightTimes:
    """The timing model (module docstring, terms 1-5).

    points_km: (M, 3) the route as flown, local `[x_km, y_km, z_m]`: home first, the
        takeoff climb up to `cruise_start_index` (0: none, as in the paper's sec. 3.3
        model), the target last.
    takeoff_alt_m: NAV_TAKEOFF altitude above home; speed_mps: the DO_CHANGE_SPEED value
        (equivalent airspeed or ground speed, per `profile.speed_type`).
    hold_s: (M-1,) seconds held on each segment (NAV_LOITER_TIME), or None.
    wind: a constant wind (None: calm).
    """
    if not speed_mps > 0.0:
        raise ValueError(f"speed_mps must be > 0, got {speed_mps}")
    r = _Route(points_km, cruise_start_index, takeoff_alt_m, profile, origin_alt_amsl_m,
               acceptance_radius_m, hold_s, wind)
    dt, g = r.dt(speed_mps)
    times = np.concatenate([[0.0], np.cumsum(dt)])
    arrival = float(times[-1] - r.radius_m / g[r.last])
    c = r.c
    limited = bool(np.any(r.vertical_s[c:] > r.horizontal[c:] / (speed_mps * r.ratio[c:])))
    return FlightTimes(times_s=times, arrival_s=arrival, ground_speed_mps=g,
                       at_vertical_limit=limited)


def _min_windy_speed(r: _Route) -> float:
    """The lowest command at which every cruise segment can be flown in the wind."""
    c = r.c
    cos_climb = np.divide(r.horizontal[c:], r.length_m[c:], out=np.ones(r.length_m.size - c),
                          where=r.length_m[c:] > 0.0)
    tas_h = r.ratio[c:] * cos_climb  # horizontal true airspeed per unit command
    # need tas_h v > |cross| and sqrt((tas_h v)^2 - cross^2) + along > 0
    need = np.maximum(np.abs(r.cross[c:]), np.hypot(r.cross[c:], np.minimum(r.along[c:], 0.0)))
    return float(np.max(need / tas_h)) * (1.0 + 1e-9)


def _solve_closed_form(form: tuple[float, float, float], arrival_s: float) -> float:
    a, b, c = form
    budget = arrival_s - a
    if budget <= 0.0:
        raise ValueError(f"no speed reaches the target by {arrival_s:.1f} s (the takeoff, "
                         f"holds and speed changes take {a:.1f} s)")
    disc = budget * budget - 4.0 * c * b
    if disc < 0.0:
        raise ValueError(f"no speed reaches the target by {arrival_s:.1f} s (acceleration, "
                         f"corners: {c:.3g} s per m/s)")
    # (budget - sqrt(disc)) / (2 c) written without the cancellation (c may be ~0 or < 0:
    # a plane's corners make arrival(v) = A + B / v - |c| v, decreasing everywhere)
    return 2.0 * b / (budget + math.sqrt(disc))


def _solve_horizontal(r: _Route, arrival_s: float) -> float:
    """`_solve_closed_form` for a horizontal-speed profile: which legs fly at their
    vertical limit depends on v (those with vertical_s > horizontal / v), so the form is
    solved for a guess of that set and the set re-made at the speed found, until it holds
    (each pass can only add legs: fixing a leg at its longer vertical time leaves the
    others less, so v rises). When the answer sits at a leg's kink (h / v = vertical_s)
    the guesses can cycle: arrival(v) is continuous and falls with v there, so it is
    then found by bisection."""
    c = r.c
    vertical = np.zeros(r.length_m.size, dtype=bool)
    for _ in range(r.length_m.size + 1):
        corners = True
        v = _solve_closed_form(r.closed_form(corners, vertical), arrival_s)
        if v < r.profile.corner_free_speed_mps and np.any(r.corner_rad > 0.0):
            corners = False
            v = _solve_closed_form(r.closed_form(corners, vertical), arrival_s)
        if not v > 0.0:  # every leg fixed at its vertical time: no v left to solve for
            break
        tas = v * r.ratio
        now = np.zeros_like(vertical)
        now[c:] = r.vertical_s[c:] > r.horizontal[c:] / tas[c:]
        if np.array_equal(now, vertical):
            return v
        vertical = now
    return _bisect_arrival(r, arrival_s)


def _bisect_arrival(r: _Route, arrival_s: float) -> float:
    """The command v with r.arrival(v) == arrival_s on the branch where arrival falls
    with v (bisection to _SOLVE_REL_TOL); ValueError when no speed is fast enough."""
    hi = 1.0
    while r.arrival(hi) > arrival_s:
        hi *= 2.0
        if hi > 1e4:
            raise ValueError(f"no speed reaches the target by {arrival_s:.1f} s (the "
                             "vertical speed limits alone take longer)")
    lo = hi
    while r.arrival(lo) <= arrival_s:
        lo *= 0.5
        if lo < 1e-9:
            return lo
    return _bisect(r, arrival_s, lo, hi)


def _bisect(r: _Route, arrival_s: float, lo: float, hi: float) -> float:
    """The command in [lo, hi] (arrival(lo) > arrival_s >= arrival(hi), arrival falling
    with v between) where arrival(v) == arrival_s, to _SOLVE_REL_TOL."""
    while hi - lo > _SOLVE_REL_TOL * hi:
        mid = 0.5 * (lo + hi)
        if r.arrival(mid) > arrival_s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _solve_capped(r: _Route, arrival_s: float) -> float:
    """Term 7's inverse: arrival(v) is A + B / v + C v on each interval between the
    commands where a corner cap starts to bind; the slowest v with arrival(v) =
    arrival_s is the root of the first piece that holds one."""
    edges = [0.0, *r.cap_speeds(), math.inf]
    error: ValueError | None = None
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        form = r.closed_form(capped_above=hi)
        try:
            v = _solve_closed_form(form, arrival_s)
        except ValueError as exc:
            error = exc
            continue
        if lo <= v <= hi:
            return v
    raise error or ValueError(f"no speed reaches the target by {arrival_s:.1f} s")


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
    wind: Wind | None = None,
) -> float:
    """The commanded speed with which `flight_times(...).arrival_s == arrival_s`.

    Calm air: arrival(v) = A + B / v + C v (terms of `flight_times`), solved in closed
    form; the slower root is the one on the branch where a higher speed arrives earlier.
    A plane in wind: arrival(v) falls with v; solved by bisection. Raises ValueError when
    no speed reaches the target by `arrival_s`.
    """
    r = _Route(points_km, cruise_start_index, takeoff_alt_m, profile, origin_alt_amsl_m,
               acceptance_radius_m, hold_s, wind)
    form = r.closed_form()
    fixed = r.takeoff_s + float(np.sum(r.hold))
    if arrival_s - fixed <= 0.0:
        raise ValueError(f"arrival at {arrival_s:.1f} s is before the takeoff and holds end "
                         f"({fixed:.1f} s)")
    if form is not None and r.cap_mps:
        return _solve_capped(r, arrival_s)
    if form is not None:
        if profile.horizontal_speed:
            return _solve_horizontal(r, arrival_s)
        v = _solve_closed_form(form, arrival_s)
        if v < profile.corner_free_speed_mps and np.any(r.corner_rad > 0.0):
            v = _solve_closed_form(r.closed_form(corners=False), arrival_s)
        return v
    lo = _min_windy_speed(r)
    hi = max(2.0 * lo, 1.0)
    for _ in range(60):  # arrival(v) falls with v: find a speed that is early enough
        if r.arrival(hi) <= arrival_s:
            break
        hi *= 2.0
    else:
        raise ValueError(f"no speed reaches the target by {arrival_s:.1f} s in this wind")
    if r.arrival(lo) < arrival_s:
        raise ValueError(f"arrival at {arrival_s:.1f} s needs a command below "
                         f"{lo:.2f} m/s, at which the wind stops the vehicle on a segment")
    return _bisect(r, arrival_s, lo, hi)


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
    wind: Wind | None = None,
) -> tuple[tuple[float, float], float]:
    """The arrival window `[earliest, latest]` for a mean cruise true airspeed (a plane)
    or ground speed (a multirotor) within `ground_speed_range_mps` (the scenario's speed
    range, sec. 3.3's `[L/vmax, L/vmin]` with the timing model), and the ratio of that speed
    to the command averaged over the cruise (to turn a wanted speed into the command)."""
    r = _Route(points_km, cruise_start_index, takeoff_alt_m, profile, origin_alt_amsl_m,
               acceptance_radius_m, hold_s, wind)
    cruise = r.length_m[r.c:]
    ratio = float(np.sum(cruise) / np.sum(cruise / r.ratio[r.c:]))
    vmin, vmax = ground_speed_range_mps
    return (r.arrival(vmax / ratio), r.arrival(vmin / ratio)), ratio
