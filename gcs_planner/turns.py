"""Turn geometry: the radius a vehicle turns on and what a path's corners demand.

A fixed-wing aircraft in a coordinated level turn at bank phi and true airspeed v
turns on a circle of radius R = v^2 / (g tan(phi)); it cannot turn tighter than
the bank limit allows. A multirotor may stop and turn on the spot (R = 0).

A corner of heading change theta flown on a circle of radius R tangent to both
legs starts R tan(theta / 2) before the vertex and ends as far after it. Each leg
is shared by the corners at its two ends, so a corner may use half of each
neighbouring leg: the largest radius a vertex allows is

    R_allow = 0.5 * min(leg before, leg after) / tan(theta / 2)

(ground lengths), and the vertex is flyable when R_min <= R_allow. `need_ratio` is
R_min tan(theta / 2) / (0.5 min(legs)): the tangent length a turn needs over what
its legs give it (<= 1 is flyable). Flying the arc instead of the two tangents
saves 2 R tan(theta / 2) - R theta of path (`arc_saving_m`), which the timing
model subtracts. docs/model.md "Turns".
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY_MPS2 = 9.80665
# Headings of legs shorter than this (m) are not a turn (a hold is a repeated vertex).
MIN_LEG_M = 1e-3
# tan(theta / 2) of a reversal (theta -> 180 deg), and below which share of |a| |b|
# the denominator |a| |b| + a.b counts as one.
MAX_TAN_HALF = math.tan(math.radians(89.99))
REVERSAL_EPS = 1e-8


def turn_radius_m(speed_mps: np.ndarray | float, bank_deg: float | None) -> np.ndarray:
    """R = v^2 / (g tan(bank)) (m) at true airspeeds speed_mps (any shape); 0 without
    a bank limit (a vehicle that may stop and turn)."""
    v = np.asarray(speed_mps, dtype=np.float64)
    if bank_deg is None:
        return np.zeros_like(v)
    return v * v / (GRAVITY_MPS2 * math.tan(math.radians(bank_deg)))


def bank_limit_deg(vehicle_type: str, max_bank_deg: float | None,
                   vehicle: str | None = None) -> float | None:
    """The bank limit that applies: the scenario's (limits.max_bank_deg), else the
    UAV's profile's (its `vehicle`, else the vehicle type's; gcs_planner.vehicles;
    None: it may stop and turn)."""
    if max_bank_deg is not None:
        return float(max_bank_deg)
    from gcs_planner.vehicles import uav_profile  # vehicles imports this module

    return uav_profile(vehicle, vehicle_type).bank_limit_deg


def corner_tangents(dx: np.ndarray, dy: np.ndarray, ground_m: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """tan(theta / 2) of the heading change at every interior vertex, and the ground
    length half of the shorter neighbouring leg gives it.

    dx, dy, ground_m: (..., S) the legs' horizontal components and lengths (m).
    Returns two (..., S-1) arrays. tan(theta / 2) = |cross| / (|a| |b| + a.b), large
    but finite for a reversal; 0 where a leg is shorter than MIN_LEG_M.
    """
    ax, ay, bx, by = dx[..., :-1], dy[..., :-1], dx[..., 1:], dy[..., 1:]
    la, lb = ground_m[..., :-1], ground_m[..., 1:]
    cross = np.abs(ax * by - ay * bx)
    denom = la * lb + (ax * bx + ay * by)
    # a reversal (denom ~ 0) is the tightest turn there is: tan(89.99 deg)
    flat = denom <= REVERSAL_EPS * la * lb
    tan_half = cross / np.where(flat, 1.0, denom)
    tan_half[flat] = MAX_TAN_HALF
    short = (la < MIN_LEG_M) | (lb < MIN_LEG_M)
    tan_half = np.where(short, 0.0, tan_half)
    return tan_half, 0.5 * np.minimum(la, lb)


def need_ratio(tan_half: np.ndarray, half_leg_m: np.ndarray, radius_m: np.ndarray | float
               ) -> np.ndarray:
    """R tan(theta / 2) / (half the shorter leg): > 1 where the turn does not fit."""
    return np.asarray(radius_m) * tan_half / np.maximum(half_leg_m, 1e-9)


def allowed_radius_m(tan_half: np.ndarray, half_leg_m: np.ndarray) -> np.ndarray:
    """The largest radius each vertex allows (inf for no turn)."""
    with np.errstate(divide="ignore"):
        return np.where(tan_half > 0.0, half_leg_m / np.where(tan_half > 0, tan_half, 1.0),
                        np.inf)


def arc_saving_m(tan_half: np.ndarray, radius_m: np.ndarray | float) -> np.ndarray:
    """Path saved by flying each corner on its arc: 2 R tan(theta/2) - R theta (m)."""
    theta = 2.0 * np.arctan(tan_half)
    return np.asarray(radius_m) * (2.0 * tan_half - theta)


def polyline_corners(points_km: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corners of a polyline (M, 3) `[x_km, y_km, z_m]` with zero-length legs (holds)
    removed: (vertex index (C,) into points_km, tan(theta/2) (C,), half leg (C,) m)."""
    pts = np.asarray(points_km, dtype=np.float64)
    d = np.diff(pts[:, :2], axis=0) * 1000.0
    g = np.hypot(d[:, 0], d[:, 1])
    keep = np.flatnonzero(g >= MIN_LEG_M)
    if keep.size < 2:
        empty = np.zeros(0)
        return np.zeros(0, dtype=np.intp), empty, empty
    tan_half, half = corner_tangents(d[keep, 0], d[keep, 1], g[keep])
    # the vertex of the corner between kept legs i and j is where leg j starts
    return keep[1:], tan_half, half


# A hold's circle is this much wider than the tightest turn at its fastest ground speed:
# the autopilot's circle controller needs bank in hand to correct (docs/missions.md
# "Holds").
HOLD_RADIUS_MARGIN = 1.2


def hold_radius_m(true_airspeed_mps: float, bank_deg: float | None, default_radius_m: float,
                  wind_mps: float = 0.0) -> float:
    """The radius (m, whole metres) a hold circle is flown on: the vehicle's default
    (its loiter radius), or HOLD_RADIUS_MARGIN x the tightest turn at the circle's
    fastest ground speed (true airspeed + wind: downwind a circle fixed over the ground
    needs the bank of that speed), whichever is larger. 0 for a vehicle without a bank
    limit (a multirotor holds on the spot)."""
    if bank_deg is None:
        return float(default_radius_m)
    need = HOLD_RADIUS_MARGIN * float(turn_radius_m(true_airspeed_mps + wind_mps, bank_deg))
    return float(max(default_radius_m, math.ceil(need)))
