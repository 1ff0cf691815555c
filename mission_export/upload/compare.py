"""The mission as a vehicle gets it, and the comparison of what was sent with what was read back.

Pure functions over `MissionItemInt`: nothing here touches a link.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import (
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    MISSION_TYPE_MISSION,
    MissionItemInt,
    deg_to_e7,
    plain_frame,
)
from mission_export.mavlink_link import VehicleIdentity, enum_name
from mission_export.upload.errors import InvalidMissionError


def sends_home_item(identity: VehicleIdentity, policy: str = "auto") -> bool:
    """Whether item 0 (home) is uploaded to this autopilot."""
    if policy == "send":
        return True
    if policy == "drop":
        return False
    return identity.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA


def validate_mission(items: Sequence[MissionItemInt], vehicle: str) -> None:
    """Refuse what no autopilot should be sent: an empty mission, seq gaps, mixed
    mission types. Field-level checks are the autopilot's (its ack says which)."""
    if len(items) == 0:
        raise InvalidMissionError(vehicle, "validate",
                                  "mission has no items (item 0 must be home)")
    for index, item in enumerate(items):
        if not isinstance(item, MissionItemInt):
            raise InvalidMissionError(vehicle, "validate",
                                      f"item {index} is a {type(item).__name__}, "
                                      "not a MissionItemInt")
        if item.seq != index:
            raise InvalidMissionError(vehicle, "validate",
                                      f"item {index} has seq {item.seq}: "
                                      "seq must count 0, 1, 2, ...")
        if item.mission_type != MISSION_TYPE_MISSION:
            raise InvalidMissionError(vehicle, "validate",
                                      f"item {index} has mission_type {item.mission_type}, "
                                      f"expected {MISSION_TYPE_MISSION} (mission)")
    # Item 0 is home: ArduPilot ignores what is uploaded there and PX4 gets it dropped.
    # A file whose home line was deleted would lose its first real command silently.
    if items[0].command != CMD_NAV_WAYPOINT:
        name = enum_name("MAV_CMD", items[0].command, prefix="MAV_CMD_")
        raise InvalidMissionError(vehicle, "validate",
                                  f"item 0 is {name}, not a home position (NAV_WAYPOINT): "
                                  "item 0 (line 0 of a .waypoints file) is home and is never "
                                  "flown, so this command would be lost; add the home line")


def mission_for_vehicle(items: Sequence[MissionItemInt], send_home: bool) -> list[MissionItemInt]:
    """The items as uploaded: all of them, or without item 0 and renumbered."""
    if send_home:
        return list(items)
    return [replace(item, seq=index) for index, item in enumerate(items[1:])]


def _float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _same_param(sent: float, got: float) -> bool:
    if math.isnan(sent):  # "not set: use the default" - whatever the autopilot keeps
        return True
    if math.isnan(got):
        return False
    return math.isclose(_float32(sent), _float32(got), rel_tol=1e-6, abs_tol=1e-4)


def command_has_location(command: int) -> bool:
    """From MAVLink's XML (`hasLocation`); unknown commands count as located."""
    entry = mavlink2.enums["MAV_CMD"].get(command)
    return True if entry is None else bool(getattr(entry, "has_location", True))


@dataclass(frozen=True)
class StorageRules:
    """What one autopilot keeps of an uploaded mission, beyond the common normalisation
    of `compare_missions` (frames as their plain twins, no frame/position for commands
    without a location, float32 params).

    unstored: command -> param indices (1-4) it accepts but does not keep (reads back
    as 0); those are not compared, and a non-zero value sent there is reported by
    `unstored_differences` for a warning. instead: what the autopilot flies by instead
    (the warning says it).
    """

    label: str
    unstored: Mapping[int, frozenset[int]] = field(default_factory=dict)
    instead: str = ""


# ArduPilot's AP_Mission keeps NAV_WAYPOINT's acceptance and pass-by radius (param2,
# param3) only in ArduPlane builds; every other vehicle (ArduCopter, Rover, Sub) reads
# them back as 0 and uses its WP_RADIUS_M parameter instead.
ARDUPILOT_NON_PLANE_UNSTORED = {CMD_NAV_WAYPOINT: frozenset({2, 3})}
# PX4 (measured on PX4 SITL, fixed wing and multicopter alike; docs/calibration.md
# "PX4 mission storage"): NAV_TAKEOFF keeps only its yaw (param4) and position, so the
# pitch (param1) and the empty param2/param3 read back as 0: a fixed-wing takeoff climbs
# at FW_TKO_PITCH_MIN. NAV_WAYPOINT's pass-by radius (param3) is not kept. Everything
# else this project writes is kept: the waypoint's hold, acceptance radius (param2, 0 =
# NAV_ACC_RAD) and yaw, DO_CHANGE_SPEED's four params (NaN included), loiter radii.
PX4_UNSTORED = {CMD_NAV_TAKEOFF: frozenset({1, 2, 3}), CMD_NAV_WAYPOINT: frozenset({3})}

ARDUPILOT_RULES = StorageRules("ArduPilot")
ARDUPILOT_NON_PLANE_RULES = StorageRules(
    "ArduPilot (not a plane)", ARDUPILOT_NON_PLANE_UNSTORED,
    "it uses its own WP_RADIUS_M for NAV_WAYPOINT")
PX4_RULES = StorageRules(
    "PX4", PX4_UNSTORED,
    "a fixed-wing takeoff climbs at FW_TKO_PITCH_MIN; waypoints pass by at NAV_ACC_RAD "
    "or the item's acceptance radius")
GENERIC_RULES = StorageRules("MAVLink")


def storage_rules(identity: VehicleIdentity) -> StorageRules:
    """The storage rules of this autopilot (by HEARTBEAT autopilot and type); any
    other autopilot is held to the whole mission as sent."""
    from mission_export.upload.speed_limits import PLANE_TYPES

    if identity.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT_RULES if identity.mav_type in PLANE_TYPES else ARDUPILOT_NON_PLANE_RULES
    if identity.autopilot == mavlink2.MAV_AUTOPILOT_PX4:
        return PX4_RULES
    return GENERIC_RULES


def unstored_params(identity: VehicleIdentity) -> dict[int, frozenset[int]]:
    """command -> param indices (1-4) this autopilot accepts but does not keep."""
    return dict(storage_rules(identity).unstored)


def unstored_differences(sent: Sequence[MissionItemInt], read: Sequence[MissionItemInt],
                         unstored: Mapping[int, Collection[int]]) -> list[str]:
    """The values of `unstored` params that did not survive (for a warning)."""
    lost = []
    for a, b in zip(sent, read, strict=False):
        for index in sorted(unstored.get(a.command, ())):
            pa, pb = a.params[index - 1], b.params[index - 1]
            if a.command == b.command and not _same_param(pa, pb):
                name = enum_name("MAV_CMD", a.command, prefix="MAV_CMD_")
                lost.append(f"seq {a.seq} {name} param{index} {pa:g} -> {pb:g}")
    return lost


def compare_missions(sent: Sequence[MissionItemInt], read: Sequence[MissionItemInt], *,
                     skip_home: bool, alt_tol_m: float = 0.011,
                     unstored: Mapping[int, Collection[int]] | None = None) -> list[str]:
    """Differences between the items sent and the items read back, normalised
    as ArduPilot and PX4 store them: *_INT frames as their plain twins (ArduPilot
    reads back 3 for 6, PX4 6 for 3); for commands
    without a location (DO_CHANGE_SPEED, ...) frame and x/y/z are not stored;
    item 0 reads back as the autopilot's own home when `skip_home`; a NaN param
    (MAVLink: "not set, use the default") matches whatever the autopilot reports.
    Altitudes are stored in cm by ArduPilot and as float32 by PX4: `alt_tol_m` covers
    the rounding. Latitude and longitude must come back exactly (both keep 1e-7 deg).
    unstored: command -> param indices the autopilot does not keep (`unstored_params`),
    not compared."""
    differences: list[str] = []
    if len(sent) != len(read):
        differences.append(f"count: sent {len(sent)} items, read back {len(read)}")
    for seq, (a, b) in enumerate(zip(sent, read, strict=False)):
        if skip_home and seq == 0:
            continue
        where = f"seq {seq}"
        if b.seq != seq:
            differences.append(f"{where}: read back with seq {b.seq}")
        if a.command != b.command:
            differences.append(f"{where}: command sent {a.command}, read back {b.command}")
            continue
        if a.autocontinue != b.autocontinue:
            differences.append(f"{where}: autocontinue sent {a.autocontinue}, "
                               f"read back {b.autocontinue}")
        skip = (unstored or {}).get(a.command, ())
        for index, (pa, pb) in enumerate(zip(a.params, b.params, strict=True), start=1):
            if index not in skip and not _same_param(pa, pb):
                differences.append(f"{where}: param{index} sent {pa}, read back {pb}")
        if not command_has_location(a.command):
            continue
        frame_a = plain_frame(a.frame)
        frame_b = plain_frame(b.frame)
        if frame_a != frame_b:
            differences.append(f"{where}: frame sent {a.frame}, read back {b.frame}")
        if (a.x, a.y) != (b.x, b.y):
            differences.append(f"{where}: x/y sent {a.x}/{a.y}, read back {b.x}/{b.y}")
        if not (abs(a.z - b.z) <= alt_tol_m or (math.isnan(a.z) and math.isnan(b.z))):
            differences.append(f"{where}: z sent {a.z}, read back {b.z}")
    return differences



def item_text(item: MissionItemInt) -> str:
    name = enum_name("MAV_CMD", item.command, prefix="MAV_CMD_")
    return (f"item {item.seq} ({name}, frame {item.frame}, params {list(item.params)}, "
            f"x={item.x} y={item.y} z={item.z})")


def ack_text(result: int) -> str:
    entry = mavlink2.enums["MAV_MISSION_RESULT"].get(result)
    return entry.description.strip().rstrip(".") if entry is not None else f"result {result}"



def item_from_message(msg) -> MissionItemInt:  # noqa: ANN001 (pymavlink message)
    if msg.get_type() == "MISSION_ITEM":  # legacy float lat/lon
        x, y = deg_to_e7(msg.x), deg_to_e7(msg.y)
    else:
        x, y = int(msg.x), int(msg.y)
    return MissionItemInt(
        seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
        autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
        param3=msg.param3, param4=msg.param4, x=x, y=y, z=msg.z,
        mission_type=getattr(msg, "mission_type", MISSION_TYPE_MISSION))



# PX4's MIS_TKO_LAND_REQ (mission feasibility check): which of a takeoff and a landing a
# mission must have before PX4 starts it. 5 is 4 on the ground (where a mission starts).
TAKEOFF_LANDING_PARAM = "MIS_TKO_LAND_REQ"
_LANDINGS = frozenset({CMD_NAV_LAND, mavlink2.MAV_CMD_NAV_VTOL_LAND})
_TAKEOFFS = frozenset({CMD_NAV_TAKEOFF, mavlink2.MAV_CMD_NAV_VTOL_TAKEOFF})


def takeoff_landing_problem(requirement: int, mission: Sequence[MissionItemInt]) -> str | None:
    """Why PX4 with this MIS_TKO_LAND_REQ would refuse to start `mission`, or None."""
    takeoff = any(it.command in _TAKEOFFS for it in mission)
    landing = any(it.command in _LANDINGS for it in mission)
    if requirement in (1, 3) and not takeoff:
        return "a takeoff is required and the mission has no NAV_TAKEOFF"
    if requirement in (2, 3) and not landing:
        return "a landing is required and the mission has no NAV_LAND"
    if requirement in (4, 5) and takeoff != landing:
        return ("a takeoff and a landing are required together and the mission has a "
                + ("takeoff but no NAV_LAND" if takeoff else "landing but no NAV_TAKEOFF"))
    return None
