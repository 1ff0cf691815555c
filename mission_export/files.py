"""Write a MissionSet as the files operators load: `<uav_id>.waypoints` and `<uav_id>.plan`."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from mission_export.fence import Fence
from mission_export.missions import MissionSet
from mission_export.qgc_plan import write_plan
from mission_export.waypoints import write_waypoints


def write_mission_files(directory: str | Path, missions: MissionSet, *,
                        firmware: Literal["ardupilot", "px4"] | None = None,
                        fence: Fence | None = None) -> list[Path]:
    """Write every UAV's `.waypoints` (QGC WPL 110) and `.plan` into `directory`
    (created if missing); returns the paths written. The .plan's cruise (fixed wing)
    or hover (multirotor) speed is the UAV's commanded speed; its firmwareType is
    `firmware`, default each UAV's own autopilot (`UAVMission.autopilot`); its
    geoFence `fence` (mission_export.fence)."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for m in missions.missions:
        wp = out / f"{m.uav_id}.waypoints"
        write_waypoints(wp, m.items)
        plan = out / f"{m.uav_id}.plan"
        write_plan(plan, m.items, vehicle_type=missions.vehicle_type,  # type: ignore[arg-type]
                   cruise_speed_mps=m.speed_mps, hover_speed_mps=m.speed_mps,
                   firmware=firmware or m.autopilot, fence=fence)  # type: ignore[arg-type]
        written += [wp, plan]
    return written
