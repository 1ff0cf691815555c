"""Bounds: every sample of every track inside the scenario's bounds."""

from __future__ import annotations

import numpy as np

from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import fmt_point

ORDER = 30
BOUNDS_TOLERANCE = 1e-6


def check(view: PlanView) -> Finding:
    b = view.scenario.bounds
    lo = np.array([b.x_km[0], b.y_km[0], b.z_m[0]]) - BOUNDS_TOLERANCE
    hi = np.array([b.x_km[1], b.y_km[1], b.z_m[1]]) + BOUNDS_TOLERANCE
    finding = Finding()
    for track in view.tracks:
        samples = view.samples(track).samples
        outside = np.any((samples < lo) | (samples > hi), axis=1)
        if outside.any():
            p = samples[int(np.argmax(outside))]
            finding.reasons.append(
                f"{track.uav_id}: leaves the bounds at {fmt_point(p)} (x_km {list(b.x_km)}, "
                f"y_km {list(b.y_km)}, z_m {list(b.z_m)})")
        finding.uav[track.uav_id] = {"inside_bounds": not outside.any()}
    return finding
