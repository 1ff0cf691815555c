"""Raw mission items mirroring MAVLink's MISSION_ITEM_INT.

Numeric constants are MAVLink's own (common.xml), taken from pymavlink so that
they cannot drift.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

# Frames (MAV_FRAME)
FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL  # 0: altitude AMSL
FRAME_MISSION = mavlink.MAV_FRAME_MISSION  # 2: no position
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3: altitude above home
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT  # 5 (deprecated twin of 0)
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6 (twin of 3)
FRAME_GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT  # 10: altitude above terrain
FRAME_GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT  # 11 (twin of 10)

# Commands (MAV_CMD)
CMD_NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT  # 16
CMD_NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM  # 17
CMD_NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME  # 19
CMD_NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
CMD_NAV_LAND = mavlink.MAV_CMD_NAV_LAND  # 21
CMD_NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF  # 22
CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED  # 178

MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION  # 0

# DO_CHANGE_SPEED param1: the speed type (MAVLink common.xml, MAV_CMD_DO_CHANGE_SPEED)
SPEED_TYPE_AIRSPEED = 0
SPEED_TYPE_GROUNDSPEED = 1
# A vehicle profile's speed_type (gcs_planner.vehicles) -> DO_CHANGE_SPEED param1
SPEED_TYPE_PARAM = {"airspeed": SPEED_TYPE_AIRSPEED, "ground_speed": SPEED_TYPE_GROUNDSPEED}

# The deprecated *_INT global frames and their plain twins: what this project writes,
# and what ArduPilot stores and reads back (docs/calibration.md: frame 6 reads back as 3).
PLAIN_FRAME_TWIN = {
    FRAME_GLOBAL_INT: FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT_INT: FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_TERRAIN_ALT_INT: FRAME_GLOBAL_TERRAIN_ALT,
}


# Frames a mission item may use: global positions and "no position". Local and body
# frames are refused (ArduPilot answers MAV_MISSION_UNSUPPORTED_FRAME:
# docs/calibration.md), so a file carrying one is refused when read already.
SUPPORTED_FRAMES = {
    FRAME_GLOBAL: "MAV_FRAME_GLOBAL",
    FRAME_MISSION: "MAV_FRAME_MISSION",
    FRAME_GLOBAL_RELATIVE_ALT: "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    FRAME_GLOBAL_INT: "MAV_FRAME_GLOBAL_INT",
    FRAME_GLOBAL_RELATIVE_ALT_INT: "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
    FRAME_GLOBAL_TERRAIN_ALT: "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    FRAME_GLOBAL_TERRAIN_ALT_INT: "MAV_FRAME_GLOBAL_TERRAIN_ALT_INT",
}
# A scenario's mission.altitude_frame -> the frame of the waypoints written for it
ALTITUDE_FRAMES = {
    "relative": FRAME_GLOBAL_RELATIVE_ALT,
    "amsl": FRAME_GLOBAL,
    "terrain": FRAME_GLOBAL_TERRAIN_ALT,
}


def plain_frame(frame: int) -> int:
    """A *_INT global frame's plain twin; any other frame as it is."""
    return PLAIN_FRAME_TWIN.get(frame, frame)


def deg_to_e7(value_deg: float) -> int:
    """Degrees to MAVLink's int32 degrees * 1e7, rounded to nearest (~1.1 cm)."""
    return int(round(value_deg * 1e7))


def e7_to_deg(value_e7: int) -> float:
    return value_e7 / 1e7


@dataclass(frozen=True)
class MissionItemInt:
    """One MISSION_ITEM_INT.

    seq: index in the mission (0 = home on ArduPilot).
    frame: MAV_FRAME; command: MAV_CMD.
    current: 1 for the current item (only on upload to a vehicle that wants it), else 0.
    autocontinue: 1 to go on to the next item automatically.
    param1..param4: command-specific (NaN allowed where MAVLink allows it).
    x: latitude, degrees * 1e7 (int32); y: longitude, degrees * 1e7 (int32).
    z: altitude in m, in the frame's reference (AMSL, above home or above terrain).
    mission_type: MAV_MISSION_TYPE (0 = mission).
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def lat_deg(self) -> float:
        return e7_to_deg(self.x)

    @property
    def lon_deg(self) -> float:
        return e7_to_deg(self.y)

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    def same_as(self, other: MissionItemInt, *, alt_tol_m: float = 0.01) -> bool:
        """Equal field by field; NaN params equal NaN; altitude within `alt_tol_m`."""

        def eq(a: float, b: float) -> bool:
            return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, abs_tol=1e-5)

        return (
            self.seq == other.seq
            and self.frame == other.frame
            and self.command == other.command
            and self.autocontinue == other.autocontinue
            and all(eq(a, b) for a, b in zip(self.params, other.params, strict=True))
            and self.x == other.x
            and self.y == other.y
            and abs(self.z - other.z) <= alt_tol_m
        )
