"""Terrain clearance: at least `limits.min_clearance_m` above the terrain once the
takeoff climb is over; during the climb, not below the terrain (ground tolerance)."""

from __future__ import annotations

import numpy as np

from gcs_planner.scenario import GROUND_TOLERANCE_M
from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import fmt_point

ORDER = 10


def check(view: PlanView) -> Finding:
    limit = view.scenario.limits.min_clearance_m
    finding = Finding()
    for track in view.tracks:
        uid = track.uav_id
        s = view.samples(track)
        if s.coverage_error is not None:
            finding.reasons.append(s.coverage_error)
        cruise = s.position >= track.cruise_start_index
        checked = cruise if cruise.any() else np.ones_like(cruise)
        i_min = int(np.flatnonzero(checked)[np.argmin(s.clearance[checked])])
        min_clearance = float(s.clearance[i_min])
        if min_clearance < limit:
            finding.reasons.append(
                f"{uid}: clearance {min_clearance:.1f} m above the terrain at "
                f"{fmt_point(s.samples[i_min])} is below the minimum {limit:g} m")
        takeoff = ~cruise
        if takeoff.any():
            i_low = int(np.flatnonzero(takeoff)[np.argmin(s.clearance[takeoff])])
            if s.clearance[i_low] < -GROUND_TOLERANCE_M:
                finding.reasons.append(
                    f"{uid}: {-s.clearance[i_low]:.1f} m below the terrain during the takeoff "
                    f"climb at {fmt_point(s.samples[i_low])}")
        finding.uav[uid] = {
            "samples": len(s.samples), "min_clearance_m": min_clearance,
            "min_clearance_at_km": tuple(float(v) for v in s.samples[i_min])}
    return finding
