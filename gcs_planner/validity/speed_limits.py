"""Speed limits: each UAV's commanded speed within the vehicle's limits
(`VehicleProfile.speed_limits_mps`) and its mean cruise ground speed within the
scenario's `speed_mps` range. Needs the schedule and the vehicle (each UAV's own: a
fleet may mix autopilots with different limits)."""

from __future__ import annotations

from gcs_planner.validity import Finding, PlanView

ORDER = 80
REL_TOL = 1e-6  # the schedule solves for T* in floating point: vmax may come out 1 ulp over


def check(view: PlanView) -> Finding:
    if view.schedule is None:
        return Finding()
    finding = Finding()
    for u in view.schedule.uavs:
        profile = view.profile_of(u.uav_id)
        if profile is None:
            continue
        lo, hi = profile.speed_limits_mps
        vmin, vmax = view.fleet[u.uav_id].speed_mps
        if not lo * (1 - REL_TOL) <= u.speed_mps <= hi * (1 + REL_TOL):
            finding.reasons.append(
                f"{u.uav_id}: the commanded speed {u.speed_mps:.2f} m/s is outside the "
                f"{profile.autopilot} {profile.vehicle_type} limits [{lo:g}, {hi:g}] m/s")
        ground = u.ground_speed_mps
        if not vmin * (1 - REL_TOL) <= ground <= vmax * (1 + REL_TOL):
            finding.reasons.append(
                f"{u.uav_id}: the mean cruise ground speed {ground:.2f} m/s is outside the "
                f"scenario's range [{vmin:g}, {vmax:g}] m/s")
    return finding
