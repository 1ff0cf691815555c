"""QGroundControl `.plan` files (JSON), writer and reader.

What QGroundControl requires on load (MissionController::_loadJsonMissionFileV2,
MissionItem::load, SimpleMissionItem::load; dev.qgroundcontrol.com "Plan File Format"):
- top level: fileType "Plan", version 1, groundStation, mission, geoFence, rallyPoints;
- mission: version 2, firmwareType (MAV_AUTOPILOT: 3 ArduPilot, 12 PX4), vehicleType
  (MAV_TYPE: 1 fixed wing, 2 quadrotor), cruiseSpeed, hoverSpeed, plannedHomePosition
  [lat, lon, alt AMSL] (home is not an item), items;
- a SimpleItem: type "SimpleItem", autoContinue (bool), command, frame, doJumpId (from
  1), params of exactly 7 values (param1-4, lat, lon, alt; NaN written as null). Items
  with a position also carry AltitudeMode (1 relative, 2 absolute, 4 terrain frame),
  Altitude and AMSLAltAboveTerrain (null unless QGC computed it): when one of the three
  is present QGroundControl requires all three.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink

from mission_export.fence import Fence, FenceFormatError, fence_from_section, geofence_section
from mission_export.items import (
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT,
    FRAME_GLOBAL_TERRAIN_ALT_INT,
    SUPPORTED_FRAMES,
    MissionItemInt,
    deg_to_e7,
)
from mission_export.qgc_plan_schema import SimpleItem, validate_plan

FIRMWARE_TYPES = {"ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,  # 3
                  "px4": mavlink.MAV_AUTOPILOT_PX4}  # 12
VEHICLE_TYPES = {"fixed_wing": mavlink.MAV_TYPE_FIXED_WING,  # 1
                 "multirotor": mavlink.MAV_TYPE_QUADROTOR}  # 2
# QGroundControl's AltitudeMode (QGroundControlQmlGlobal::AltMode) per MAVLink frame
ALTITUDE_MODES = {
    FRAME_GLOBAL_RELATIVE_ALT: 1, FRAME_GLOBAL_RELATIVE_ALT_INT: 1,
    FRAME_GLOBAL: 2, FRAME_GLOBAL_INT: 2,
    FRAME_GLOBAL_TERRAIN_ALT: 4, FRAME_GLOBAL_TERRAIN_ALT_INT: 4,
}
ALTITUDE_MODE_MIXED = 0
GROUND_STATION = "gcs-planner"


class PlanFormatError(ValueError):
    """A `.plan` that QGroundControl would refuse or that holds what we cannot read;
    the message names the JSON path (e.g. `mission.items[3].params`)."""


@dataclass(frozen=True)
class PlanDocument:
    """A `.plan` read back. items: home (from plannedHomePosition, MAV_FRAME_GLOBAL) as
    item 0, then the SimpleItems, numbered from 1 (as in a `.waypoints` file)."""

    items: list[MissionItemInt]
    firmware_type: int
    vehicle_type: int
    cruise_speed_mps: float
    hover_speed_mps: float
    ground_station: str
    fence: Fence = Fence()  # the geoFence section (empty: no fence)


def _param(value: float) -> float | None:
    v = float(value)
    if math.isinf(v):
        raise PlanFormatError(f"{v} cannot be written to a .plan")
    return None if math.isnan(v) else v


def plan_dict(
    items: Sequence[MissionItemInt],
    *,
    vehicle_type: Literal["fixed_wing", "multirotor"],
    cruise_speed_mps: float,
    hover_speed_mps: float | None = None,
    firmware: Literal["ardupilot", "px4"] = "ardupilot",
    fence: Fence | None = None,
) -> dict[str, Any]:
    """The `.plan` as a dict. items: item 0 = home (becomes plannedHomePosition);
    fence: the geoFence section (mission_export.fence), else an empty one."""
    if firmware not in FIRMWARE_TYPES:
        raise PlanFormatError(f"firmware must be one of {sorted(FIRMWARE_TYPES)}, "
                              f"got {firmware!r}")
    if vehicle_type not in VEHICLE_TYPES:
        raise PlanFormatError(f"vehicle_type must be one of {sorted(VEHICLE_TYPES)}, "
                              f"got {vehicle_type!r}")
    if len(items) < 2:
        raise PlanFormatError("a .plan needs home and at least one mission item")
    home = items[0]
    if home.frame not in (FRAME_GLOBAL, FRAME_GLOBAL_INT):
        raise PlanFormatError(f"item 0 (home) must be MAV_FRAME_GLOBAL, got frame {home.frame}")
    out = []
    modes = set()
    for jump_id, item in enumerate(items[1:], start=1):
        if item.frame not in SUPPORTED_FRAMES:
            raise PlanFormatError(f"item {jump_id}: unsupported frame {item.frame}")
        entry: dict[str, Any] = {}
        mode = ALTITUDE_MODES.get(item.frame)
        if mode is not None:
            modes.add(mode)
            entry["AMSLAltAboveTerrain"] = None
            entry["Altitude"] = _param(item.z)
            entry["AltitudeMode"] = mode
        entry.update({
            "autoContinue": bool(item.autocontinue),
            "command": int(item.command),
            "doJumpId": jump_id,
            "frame": int(item.frame),
            "params": [_param(item.param1), _param(item.param2), _param(item.param3),
                       _param(item.param4), item.x / 1e7, item.y / 1e7, _param(item.z)],
            "type": "SimpleItem",
        })
        out.append(entry)
    hover = cruise_speed_mps if hover_speed_mps is None else hover_speed_mps
    return {
        "fileType": "Plan",
        "geoFence": geofence_section(fence or Fence()),
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": float(cruise_speed_mps),
            "firmwareType": FIRMWARE_TYPES[firmware],
            "globalPlanAltitudeMode": modes.pop() if len(modes) == 1 else ALTITUDE_MODE_MIXED,
            "hoverSpeed": float(hover),
            "items": out,
            "plannedHomePosition": [home.x / 1e7, home.y / 1e7, float(home.z)],
            "vehicleType": VEHICLE_TYPES[vehicle_type],
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def format_plan(
    items: Sequence[MissionItemInt],
    *,
    vehicle_type: Literal["fixed_wing", "multirotor"],
    cruise_speed_mps: float,
    hover_speed_mps: float | None = None,
    firmware: Literal["ardupilot", "px4"] = "ardupilot",
    fence: Fence | None = None,
) -> str:
    """The `.plan` JSON text (indented as QGroundControl writes it, no NaN tokens)."""
    data = plan_dict(items, vehicle_type=vehicle_type, cruise_speed_mps=cruise_speed_mps,
                     hover_speed_mps=hover_speed_mps, firmware=firmware, fence=fence)
    return json.dumps(data, indent=4, allow_nan=False) + "\n"


def write_plan(
    path: str | Path,
    items: Sequence[MissionItemInt],
    *,
    vehicle_type: Literal["fixed_wing", "multirotor"],
    cruise_speed_mps: float,
    hover_speed_mps: float | None = None,
    firmware: Literal["ardupilot", "px4"] = "ardupilot",
    fence: Fence | None = None,
) -> None:
    """Write `items` (item 0 = home) as a QGroundControl `.plan` file."""
    text = format_plan(items, vehicle_type=vehicle_type, cruise_speed_mps=cruise_speed_mps,
                       hover_speed_mps=hover_speed_mps, firmware=firmware, fence=fence)
    Path(path).write_text(text, encoding="utf-8", newline="\n")


def _simple_item(obj: SimpleItem, seq: int, where: str) -> MissionItemInt:
    p = [math.nan if v is None else float(v) for v in obj.params]
    lat = 0.0 if math.isnan(p[4]) else p[4]
    lon = 0.0 if math.isnan(p[5]) else p[5]
    if not -90.0 <= lat <= 90.0 or not -180.0 <= lon <= 180.0:
        raise PlanFormatError(f"{where}.params: latitude {lat} / longitude {lon} out of range")
    z = 0.0 if math.isnan(p[6]) else p[6]
    return MissionItemInt(seq=seq, frame=obj.frame, command=obj.command,
                          autocontinue=int(obj.autoContinue),
                          param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                          x=deg_to_e7(lat), y=deg_to_e7(lon), z=z)


def parse_plan(text: str) -> PlanDocument:
    """Read `.plan` JSON text; refuse what QGroundControl would refuse, naming the path
    (the file's schema: `mission_export.qgc_plan_schema`)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFormatError(f"not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
                              ) from None
    try:
        plan = validate_plan(data)
    except ValueError as exc:
        raise PlanFormatError(str(exc)) from None
    mission = plan.mission
    hl, hn, ha = (float(v) for v in mission.plannedHomePosition)
    items = [MissionItemInt(seq=0, frame=FRAME_GLOBAL, command=CMD_NAV_WAYPOINT,
                            x=deg_to_e7(hl), y=deg_to_e7(hn), z=ha)]
    for k, obj in enumerate(mission.items):
        where = f"mission.items[{k}]"
        if obj.doJumpId != k + 1:
            raise PlanFormatError(f"{where}.doJumpId: is {obj.doJumpId}, expected {k + 1}")
        items.append(_simple_item(obj, k + 1, where))
    try:
        fence = fence_from_section(data["geoFence"])
    except FenceFormatError as exc:
        raise PlanFormatError(str(exc)) from None
    return PlanDocument(items=items, firmware_type=mission.firmwareType,
                        vehicle_type=mission.vehicleType,
                        cruise_speed_mps=float(mission.cruiseSpeed),
                        hover_speed_mps=float(mission.hoverSpeed),
                        ground_station=plan.groundStation, fence=fence)


def read_plan(path: str | Path) -> PlanDocument:
    """Read a `.plan` file; errors name the file and the JSON path."""
    p = Path(path)
    try:
        return parse_plan(p.read_text(encoding="utf-8"))
    except PlanFormatError as exc:
        raise PlanFormatError(f"{p}: {exc}") from None

