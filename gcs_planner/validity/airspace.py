"""Airspace: no sample of a flown polyline inside a no-fly or threat zone
(gcs_planner/airspace.py; docs/model.md "Airspace")."""

from __future__ import annotations

import numpy as np

from gcs_planner.airspace import airspace_for
from gcs_planner.validity import Finding, PlanView
from gcs_planner.validity._geometry import fmt_point, sample_track

ORDER = 36
# Denser than the clearance check's 100 m: a zone's corner is cut in less.
AIRSPACE_SPACING_M = 25.0


def check(view: PlanView) -> Finding:
    airspace = airspace_for(view.scenario)
    finding = Finding()
    if not airspace:
        return finding
    for track in view.tracks:
        samples, _ = sample_track(np.asarray(track.points_km, dtype=np.float64),
                                  AIRSPACE_SPACING_M)
        zone = airspace.zone_at(samples[:, 0], samples[:, 1], samples[:, 2])
        for k in np.unique(zone[zone >= 0]):
            first = int(np.argmax(zone == k))
            finding.reasons.append(
                f"{track.uav_id}: enters {airspace.zones[k].name} at {fmt_point(samples[first])}"
                f" ({int(np.count_nonzero(zone == k))} samples inside)")
        finding.uav[track.uav_id] = {"airspace_samples_inside": int(np.count_nonzero(zone >= 0))}
    return finding
