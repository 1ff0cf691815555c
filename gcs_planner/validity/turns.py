"""Turns: every corner of the cruise flyable at the bank limit (gcs_planner.turns):
the tangent length a turn needs at the speed flown there over what its legs give
(docs/model.md "Turns"). No bank limit (a multirotor stops and turns): nothing to check.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.result import FlightTrack
from gcs_planner.turns import allowed_radius_m, need_ratio, polyline_corners, turn_radius_m
from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import fmt_point, to_metres

ORDER = 35
# A corner may need this much more room than its legs give (rounding of the
# exported positions, ~1 cm) before it counts as too tight.
TURN_TOLERANCE = 1e-3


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
    d = np.linalg.norm(np.diff(to_metres(pts[c:]), axis=0), axis=1)
    if track.ground_speed_mps is not None:  # the timing model's (corners cut on arcs)
        leg_speed = np.asarray(track.ground_speed_mps, dtype=np.float64)[c:]
    else:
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
            f"{track.uav_id}: the {theta:.0f} deg turn at {fmt_point(pts[c + vertex[k]])} "
            f"needs a radius of {radius[k]:.0f} m at {speed[k]:.1f} m/s and "
            f"{bank_deg:g} deg bank; its legs allow {allowed:.0f} m")
    return float(need.max()), reasons


def check(view: PlanView) -> Finding:
    banks = dict(zip((u.id for u in view.scenario.fleet), view.scenario.bank_limits_deg(),
                     strict=True))
    finding = Finding()
    for track in view.tracks:
        need, reasons = turn_check(track, banks[track.uav_id])
        finding.reasons.extend(reasons)
        finding.uav[track.uav_id] = {"max_turn_need": need}
    return finding
