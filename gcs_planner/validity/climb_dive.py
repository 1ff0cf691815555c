"""Climb and dive: no cruise segment steeper than `limits.max_climb_deg` up or
`limits.max_dive_deg` down."""

from __future__ import annotations

import numpy as np

from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import fmt_point, to_metres

ORDER = 20


def check(view: PlanView) -> Finding:
    limits = view.scenario.limits
    finding = Finding()
    for track in view.tracks:
        uid = track.uav_id
        pts = np.asarray(track.points_km, dtype=np.float64)
        max_climb = max_dive = 0.0
        if len(pts) >= 2:
            d = np.diff(to_metres(pts), axis=0)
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
                    finding.reasons.append(
                        f"{uid}: climb {max_climb:.1f} deg on segment {s} (from "
                        f"{fmt_point(pts[s])}) exceeds the maximum {limits.max_climb_deg:g} deg")
                if max_dive > limits.max_dive_deg:
                    s = int(idx[np.argmin(a)])
                    finding.reasons.append(
                        f"{uid}: dive {max_dive:.1f} deg on segment {s} (from "
                        f"{fmt_point(pts[s])}) exceeds the maximum {limits.max_dive_deg:g} deg")
        finding.uav[uid] = {"max_climb_deg": max_climb, "max_dive_deg": max_dive}
    return finding
