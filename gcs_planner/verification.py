"""Verification of the polylines the autopilots will fly (SPEC "Plan result and
verification"), against the scenario's `limits`.

Works on any timed polylines (`FlightTrack`), not only the planner's own paths: the
mission exporter re-runs it on the tracks rebuilt from the MAVLink items.

Per UAV (sampled every <= SAMPLE_SPACING_M along the track): minimum clearance above
the terrain from `cruise_start_index` on (before it, the takeoff climb, only "not
below the terrain", with the scenario's ground tolerance), the steepest climb and
dive of the cruise segments, and whether every sample is inside the bounds.
For the fleet: arrival times (each track's last vertex time) and their spread, and
the minimum 3-D separation between any two UAVs flying their schedules, computed
exactly on the piecewise-linear motion (both UAVs move in straight lines between
the merged vertex times, so the distance's minimum on each piece is closed-form).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs_planner.result import FleetVerification, FlightTrack, UAVVerification
from gcs_planner.scenario import GROUND_TOLERANCE_M, Scenario
from gcs_planner.terrain import TerrainCoverageError, TerrainSurface, terrain_for
from gcs_planner.turns import allowed_radius_m, need_ratio, polyline_corners, turn_radius_m

SAMPLE_SPACING_M = 100.0  # SPEC: "sampled every <= 100 m"
# Separation: time-grid pieces short enough that the shared-target exemption (judged
# at each piece's midpoint) is accurate to a few tens of metres.
SEPARATION_STEP_M = 50.0
BOUNDS_TOLERANCE = 1e-6
# A corner may need this much more room than its legs give (rounding of the
# exported positions, ~1 cm) before it counts as too tight.
TURN_TOLERANCE = 1e-3


def _to_metres(points_km: np.ndarray) -> np.ndarray:
    out = np.array(points_km, dtype=np.float64)
    out[:, :2] *= 1000.0
    return out


def sample_track(points_km: np.ndarray, spacing_m: float = SAMPLE_SPACING_M
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Points every <= spacing_m along a polyline (M, 3): (samples (S, 3) in
    `[x_km, y_km, z_m]`, position (S,) = segment index + fraction along it)."""
    pts = np.asarray(points_km, dtype=np.float64)
    if len(pts) == 1:
        return pts.copy(), np.zeros(1)
    seg_m = np.linalg.norm(np.diff(_to_metres(pts), axis=0), axis=1)
    pieces = np.maximum(np.ceil(seg_m / spacing_m).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(seg_m)), pieces)
    first = np.cumsum(pieces) - pieces
    frac = (np.arange(pieces.sum()) - np.repeat(first, pieces)) / np.repeat(pieces, pieces)
    d = np.diff(pts, axis=0)
    samples = pts[seg] + frac[:, None] * d[seg]
    samples = np.vstack([samples, pts[-1]])
    position = np.concatenate([seg + frac, [len(seg_m)]])
    return samples, position


def _fmt_point(p: np.ndarray) -> str:
    return f"[{p[0]:.3f} km, {p[1]:.3f} km, {p[2]:.1f} m]"


def _check_track(track: FlightTrack) -> None:
    pts = np.asarray(track.points_km)
    times = np.asarray(track.times_s)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"track {track.uav_id}: points_km must be (M, 3), got {pts.shape}")
    if times.shape != (len(pts),):
        raise ValueError(f"track {track.uav_id}: times_s must be ({len(pts)},), got {times.shape}")
    if not (np.isfinite(pts).all() and np.isfinite(times).all()):
        raise ValueError(f"track {track.uav_id}: points and times must be finite")
    if np.any(np.diff(times) < 0.0):
        raise ValueError(f"track {track.uav_id}: times_s must be non-decreasing")
    if not 0 <= track.cruise_start_index < len(pts):
        raise ValueError(f"track {track.uav_id}: cruise_start_index "
                         f"{track.cruise_start_index} is not a vertex index (0..{len(pts) - 1})")


def turn_check(track: FlightTrack, bank_deg: float | None) -> tuple[float, list[str]]:
    """The tightest corner of the cruise (from cruise_start_index on): the room it
    needs over the room its legs give (<= 1 flyable, gcs_planner.turns) and a reason
    per corner tighter than the bank limit allows at the speed flown there (the
    faster of its two legs)."""
    if bank_deg is None:
        return 0.0, []
    c = track.cruise_start_index
    pts = np.asarray(track.points_km, dtype=np.float64)
    times = np.asarray(track.times_s, dtype=np.float64)
    vertex, tan_half, half_leg = polyline_corners(pts[c:])
    if vertex.size == 0:
        return 0.0, []
    d = np.linalg.norm(np.diff(_to_metres(pts[c:]), axis=0), axis=1)
    dt = np.diff(times[c:])
    with np.errstate(divide="ignore", invalid="ignore"):
        leg_speed = np.where(dt > 0.0, d / dt, 0.0)
    # the legs before and after each corner (holds, zero-length legs, skipped)
    moving = np.flatnonzero(d >= 1e-3)
    after = np.searchsorted(moving, vertex)
    speed = np.maximum(leg_speed[moving[after - 1]], leg_speed[moving[after]])
    radius = turn_radius_m(speed, bank_deg)
    need = need_ratio(tan_half, half_leg, radius)
    reasons = []
    for k in np.flatnonzero(need > 1.0 + TURN_TOLERANCE):
        theta = float(np.degrees(2.0 * np.arctan(tan_half[k])))
        allowed = float(allowed_radius_m(tan_half[k], half_leg[k]))
        reasons.append(
            f"{track.uav_id}: the {theta:.0f} deg turn at {_fmt_point(pts[c + vertex[k]])} "
            f"needs a radius of {radius[k]:.0f} m at {speed[k]:.1f} m/s and "
            f"{bank_deg:g} deg bank; its legs allow {allowed:.0f} m")
    return float(need.max()), reasons


def verify_uav(scenario: Scenario, terrain: TerrainSurface, track: FlightTrack,
               safe_height_m: float) -> tuple[UAVVerification, list[str]]:
    """Terrain clearance, climb/dive and bounds of one track; the reasons it fails."""
    limits = scenario.limits
    uid = track.uav_id
    pts = np.asarray(track.points_km, dtype=np.float64)
    samples, position = sample_track(pts)
    reasons: list[str] = []
    try:
        ground = terrain.height(samples[:, 0], samples[:, 1])
    except TerrainCoverageError as exc:  # a DEM without data under part of the track
        reasons.append(f"{uid}: {exc}")
        ground = _ground_where_known(terrain, samples)
    # no terrain (reported above): no clearance to check there
    clearance = np.where(np.isnan(ground), np.inf, samples[:, 2] - ground)
    cruise = position >= track.cruise_start_index

    checked = cruise if cruise.any() else np.ones_like(cruise)
    i_min = int(np.flatnonzero(checked)[np.argmin(clearance[checked])])
    min_clearance = float(clearance[i_min])
    if min_clearance < limits.min_clearance_m:
        reasons.append(
            f"{uid}: clearance {min_clearance:.1f} m above the terrain at "
            f"{_fmt_point(samples[i_min])} is below the minimum {limits.min_clearance_m:g} m")
    takeoff = ~cruise
    if takeoff.any():
        i_low = int(np.flatnonzero(takeoff)[np.argmin(clearance[takeoff])])
        if clearance[i_low] < -GROUND_TOLERANCE_M:
            reasons.append(
                f"{uid}: {-clearance[i_low]:.1f} m below the terrain during the takeoff climb "
                f"at {_fmt_point(samples[i_low])}")

    max_climb = max_dive = 0.0
    if len(pts) >= 2:
        d = np.diff(_to_metres(pts), axis=0)
        angle = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
        moving = np.linalg.norm(d, axis=1) > 0.0
        seg_cruise = (np.arange(len(d)) >= track.cruise_start_index) & moving
        if seg_cruise.any():
            a = angle[seg_cruise]
            idx = np.flatnonzero(seg_cruise)
            max_climb = float(max(a.max(), 0.0))
            max_dive = float(max(-a.min(), 0.0))
            if max_climb > limits.max_climb_deg:
                s = int(idx[np.argmax(a)])
                reasons.append(f"{uid}: climb {max_climb:.1f} deg on segment {s} (from "
                               f"{_fmt_point(pts[s])}) exceeds the maximum "
                               f"{limits.max_climb_deg:g} deg")
            if max_dive > limits.max_dive_deg:
                s = int(idx[np.argmin(a)])
                reasons.append(f"{uid}: dive {max_dive:.1f} deg on segment {s} (from "
                               f"{_fmt_point(pts[s])}) exceeds the maximum "
                               f"{limits.max_dive_deg:g} deg")

    b = scenario.bounds
    lo = np.array([b.x_km[0], b.y_km[0], b.z_m[0]]) - BOUNDS_TOLERANCE
    hi = np.array([b.x_km[1], b.y_km[1], b.z_m[1]]) + BOUNDS_TOLERANCE
    outside = np.any((samples < lo) | (samples > hi), axis=1)
    if outside.any():
        p = samples[int(np.argmax(outside))]
        reasons.append(f"{uid}: leaves the bounds at {_fmt_point(p)} (x_km {list(b.x_km)}, "
                       f"y_km {list(b.y_km)}, z_m {list(b.z_m)})")

    turn_need, why = turn_check(track, scenario.bank_limit_deg())
    reasons.extend(why)

    result = UAVVerification(
        uav_id=uid, samples=len(samples), min_clearance_m=min_clearance,
        min_clearance_at_km=tuple(float(v) for v in samples[i_min]),
        max_climb_deg=max_climb, max_dive_deg=max_dive, inside_bounds=not outside.any(),
        safe_height_m=safe_height_m, max_turn_need=turn_need,
    )
    return result, reasons


def _ground_where_known(terrain: TerrainSurface, samples: np.ndarray) -> np.ndarray:
    """Terrain height under each sample, NaN where the terrain has none."""
    out = np.full(len(samples), np.nan)
    for i, (x, y) in enumerate(samples[:, :2]):
        try:
            out[i] = float(terrain.height(np.array([x]), np.array([y]))[0])
        except TerrainCoverageError:
            pass
    return out


def _positions_m(track: FlightTrack, times: np.ndarray) -> np.ndarray:
    pts = _to_metres(np.asarray(track.points_km))
    t = np.asarray(track.times_s, dtype=np.float64)
    return np.stack([np.interp(times, t, pts[:, i]) for i in range(3)], axis=1)


def _max_speed_mps(track: FlightTrack) -> float:
    pts = _to_metres(np.asarray(track.points_km))
    if len(pts) < 2:
        return 0.0
    dist = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    dt = np.diff(np.asarray(track.times_s, dtype=np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.where(dt > 0.0, dist / dt, 0.0)
    return float(speed.max())


def pair_separation(a: FlightTrack, b: FlightTrack, shared_radius_m: float
                    ) -> tuple[float, float] | None:
    """Minimum distance (m) between two UAVs while both fly, and when (s).

    Both are checked over the times both tracks cover. If their final points are
    within shared_radius_m of each other (one target for both), moments when both are
    within shared_radius_m of their final points are not counted. None: nothing to
    compare (no common time, or all of it exempt).
    """
    ta = np.asarray(a.times_s, dtype=np.float64)
    tb = np.asarray(b.times_s, dtype=np.float64)
    t0, t1 = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if t1 < t0:
        return None
    speed = max(_max_speed_mps(a), _max_speed_mps(b), 1e-9)
    steps = int(min(max(math.ceil((t1 - t0) * speed / SEPARATION_STEP_M), 1), 200_000))
    grid = np.linspace(t0, t1, steps + 1)
    inner = np.concatenate([ta, tb])
    times = np.unique(np.concatenate([grid, inner[(inner > t0) & (inner < t1)]]))
    pa = _positions_m(a, times)
    pb = _positions_m(b, times)
    rel = pb - pa
    if len(times) == 1:
        dist = np.linalg.norm(rel, axis=1)
        s = np.zeros(1)
        keep = np.ones(1, dtype=bool)
        t_min = times
    else:
        p0, d = rel[:-1], np.diff(rel, axis=0)
        dd = np.einsum("ij,ij->i", d, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(dd > 0.0, np.clip(-np.einsum("ij,ij->i", p0, d) / dd, 0.0, 1.0), 0.0)
        closest = p0 + s[:, None] * d
        dist = np.linalg.norm(closest, axis=1)
        t_min = times[:-1] + s * np.diff(times)
        keep = np.ones(len(dist), dtype=bool)
        end_a = _to_metres(np.asarray(a.points_km))[-1]
        end_b = _to_metres(np.asarray(b.points_km))[-1]
        if np.linalg.norm(end_a - end_b) <= shared_radius_m:
            mid = 0.5 * (times[:-1] + times[1:])
            near_a = np.linalg.norm(_positions_m(a, mid) - end_a, axis=1) <= shared_radius_m
            near_b = np.linalg.norm(_positions_m(b, mid) - end_b, axis=1) <= shared_radius_m
            keep = ~(near_a & near_b)
    if not keep.any():
        return None
    i = int(np.flatnonzero(keep)[np.argmin(dist[keep])])
    return float(dist[i]), float(t_min[i])


def verify_tracks(scenario: Scenario, tracks: Sequence[FlightTrack]) -> FleetVerification:
    """Check the tracks the fleet will fly against the scenario's terrain, bounds and
    limits. Every track's uav_id must be a UAV of the scenario (ValueError otherwise).
    feasible is True when no reason was found; each reason names the UAV(s) and the
    numbers."""
    if not tracks:
        raise ValueError("verify_tracks: no tracks")
    fleet = {u.id: u for u in scenario.fleet}
    seen: set[str] = set()
    for tr in tracks:
        if tr.uav_id not in fleet:
            raise ValueError(f"track {tr.uav_id!r} is not a UAV of the scenario "
                             f"(fleet: {', '.join(fleet)})")
        if tr.uav_id in seen:
            raise ValueError(f"track {tr.uav_id!r} given twice")
        seen.add(tr.uav_id)
        _check_track(tr)
    limits = scenario.limits
    terrain = terrain_for(scenario)
    uavs: list[UAVVerification] = []
    reasons: list[str] = []
    for tr in tracks:
        v, why = verify_uav(scenario, terrain, tr, fleet[tr.uav_id].safe_height_m)
        uavs.append(v)
        reasons.extend(why)

    arrivals = {tr.uav_id: float(np.asarray(tr.times_s)[-1]) for tr in tracks}
    spread = max(arrivals.values()) - min(arrivals.values())
    if spread > limits.max_arrival_spread_s:
        first = min(arrivals, key=arrivals.__getitem__)
        last = max(arrivals, key=arrivals.__getitem__)
        reasons.append(f"arrival spread {spread:.1f} s ({first} at {arrivals[first]:.1f} s, "
                       f"{last} at {arrivals[last]:.1f} s) exceeds the maximum "
                       f"{limits.max_arrival_spread_s:g} s")

    # No pair compared (one UAV, or no common flying time): report the planning
    # space's diagonal, finite so that the result survives JSON; pair stays None.
    b = scenario.bounds
    min_sep = math.dist((1000.0 * b.x_km[0], 1000.0 * b.y_km[0], b.z_m[0]),
                        (1000.0 * b.x_km[1], 1000.0 * b.y_km[1], b.z_m[1]))
    pair: tuple[str, str] | None = None
    at: float | None = None
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            found = pair_separation(tracks[i], tracks[j], limits.shared_target_radius_m)
            if found is None:
                continue
            dist, t = found
            if dist < limits.min_separation_m:
                reasons.append(f"{tracks[i].uav_id} and {tracks[j].uav_id}: separation "
                               f"{dist:.1f} m at t = {t:.1f} s is below the minimum "
                               f"{limits.min_separation_m:g} m")
            if dist < min_sep:
                min_sep, pair, at = dist, (tracks[i].uav_id, tracks[j].uav_id), t

    return FleetVerification(
        uavs=uavs, arrival_times_s=arrivals, arrival_time_s=max(arrivals.values()),
        arrival_spread_s=spread, min_separation_m=min_sep, min_separation_pair=pair,
        min_separation_at_s=at, feasible=not reasons, reasons=reasons,
    )
