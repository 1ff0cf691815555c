"""Takeoff climb: the climb after takeoff must out-climb the terrain under it.

Clearance is required only once the climb is over (`clearance`), and a plane launched
up a slope steeper than its climb (ArduPlane: ~8 deg, 50 m over 346 m: the takeoff
table of docs/calibration.md) flies into the hill before that. At every point of the
climb (straight from home to its end, sampled every CLIMB_SAMPLE_M) the UAV must be
clear of the ground by at least CLIMB_CLEARANCE_FRACTION of the height gained over
home. Needs the vehicle: a point mass (the paper's model) has no takeoff phase.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs_planner.result import FlightTrack
from gcs_planner.terrain import TerrainSurface
from gcs_planner.validity import Finding, PlanView

ORDER = 60
CLIMB_CLEARANCE_FRACTION = 0.5
CLIMB_SAMPLE_M = 20.0


def climb_reasons(terrain: TerrainSurface, tracks: Sequence[FlightTrack]) -> list[str]:
    """One reason per track whose climb (vertex 0 to cruise_start_index) comes too
    close to the terrain; [] when every climb is clear."""
    reasons = []
    for track in tracks:
        home, end = track.points_km[0], track.points_km[track.cruise_start_index]
        run_m = float(np.hypot(*(end[:2] - home[:2]))) * 1000.0
        s = np.linspace(0.0, 1.0, max(2, int(math.ceil(run_m / CLIMB_SAMPLE_M)) + 1))[1:]
        pts = home + s[:, None] * (end - home)
        clearance = pts[:, 2] - np.asarray(terrain.height(pts[:, 0], pts[:, 1]))
        short = clearance - CLIMB_CLEARANCE_FRACTION * (pts[:, 2] - home[2])
        k = int(np.argmin(short))
        if short[k] < 0.0:
            x, y, z = pts[k]
            reasons.append(
                f"{track.uav_id}: the takeoff climb passes {clearance[k]:.1f} m above the "
                f"terrain at [{x:.3f} km, {y:.3f} km, {z:.1f} m], {pts[k, 2] - home[2]:.0f} m "
                "above home: the ground rises about as fast as the climb (launch it another "
                "way or move the start)")
    return reasons


def check(view: PlanView) -> Finding:
    def climbs(uav_id: str) -> bool:
        profile = view.profile_of(uav_id)
        return profile is not None and profile.vehicle_type != "point_mass"
    return Finding(reasons=climb_reasons(
        view.terrain, [t for t in view.tracks if climbs(t.uav_id)]))
