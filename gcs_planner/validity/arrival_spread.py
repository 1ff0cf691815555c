"""Arrival spread: the UAVs reach their targets (each track's last vertex) within
`limits.max_arrival_spread_s` of each other."""

from __future__ import annotations

import numpy as np

from gcs_planner.validity import Finding, PlanView

ORDER = 40


def check(view: PlanView) -> Finding:
    limit = view.scenario.limits.max_arrival_spread_s
    arrivals = {tr.uav_id: float(np.asarray(tr.times_s)[-1]) for tr in view.tracks}
    spread = max(arrivals.values()) - min(arrivals.values())
    finding = Finding(fleet={"arrival_times_s": arrivals,
                             "arrival_time_s": max(arrivals.values()),
                             "arrival_spread_s": spread})
    if spread > limit:
        first = min(arrivals, key=arrivals.__getitem__)
        last = max(arrivals, key=arrivals.__getitem__)
        finding.reasons.append(
            f"arrival spread {spread:.1f} s ({first} at {arrivals[first]:.1f} s, "
            f"{last} at {arrivals[last]:.1f} s) exceeds the maximum {limit:g} s")
    return finding
