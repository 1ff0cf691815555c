"""Upload missions to autopilots over MAVLink and prove them by reading them back.

The MAVLink mission protocol (mavlink.io, "Mission Protocol"), ground-station side:

    upload:    MISSION_COUNT -> (MISSION_REQUEST_INT | MISSION_REQUEST) -> MISSION_ITEM_INT
               ... -> MISSION_ACK
    read-back: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT -> MISSION_ITEM_INT
               ... -> MISSION_ACK (sent by us)

Timeouts are the protocol's recommended ones (1500 ms default, 250 ms for mission
items); re-sends are bounded by time, not by a count: a transfer the vehicle dropped
is started again, one that makes no progress for `stall_timeout_s` fails, and a
per-vehicle total timeout bounds everything, so a lossy link still delivers and a
silent or misbehaving vehicle ends in a typed error, never a hang (docs/upload.md).

What each autopilot expects (detected from its HEARTBEAT):
- ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA): item 0 is home; it is sent and then
  replaced by the autopilot's own home, so the read-back skips it.
- PX4 and every other autopilot, GENERIC included: the MAVLink spec's mission,
  where seq 0 is the first real item; the home item is dropped and the rest
  renumbered from 0. `UploadOptions.home_item` overrides the choice.

Several vehicles upload concurrently, one thread and one connection each;
`upload_missions` returns one `UploadResult` per vehicle and never raises for
one vehicle's failure. docs/upload.md has the whole story.

The package, one concern a module (the names below are re-exported here):
    options       UploadOptions, UploadResult
    errors        MissionUploadError and its typed subclasses
    compare       the mission as a vehicle gets it; sent vs read-back comparison
    speed_limits  the speed preflight (autopilot speed parameters vs DO_CHANGE_SPEED)
    transfer      the upload transfer as a state machine (one handler per message/timeout)
    session       VehicleSession: link, identity, read-back, clear, the upload steps
    entry         upload_mission (one vehicle), upload_missions (a fleet, concurrently)
"""

from mission_export.items import SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED
from mission_export.upload.compare import (
    StorageRules,
    command_has_location,
    compare_missions,
    mission_for_vehicle,
    sends_home_item,
    storage_rules,
    takeoff_landing_problem,
    unstored_differences,
    unstored_params,
    validate_mission,
)
from mission_export.upload.entry import upload_mission, upload_missions
from mission_export.upload.errors import (
    ConnectionFailedError,
    InvalidMissionError,
    MissionAckError,
    MissionRequirementError,
    MissionTimeoutError,
    MissionUploadError,
    NoHeartbeatError,
    ReadbackMismatchError,
    SpeedLimitError,
)
from mission_export.upload.options import HOME_ITEM_POLICIES, UploadOptions, UploadResult
from mission_export.upload.session import VehicleSession
from mission_export.upload.speed_limits import (
    ARDUCOPTER_RULE,
    ARDUPLANE_RULE,
    COPTER_TYPES,
    PLANE_TYPES,
    PX4_FIXED_WING_RULE,
    PX4_MULTICOPTER_RULE,
    SpeedLimitRule,
    speed_commands,
    speed_limit_rule,
)
from mission_export.upload.transfer import (
    BOOT_BACKOFF_MAX_S,
    BOOT_GRACE_S,
    CAPACITY_TEXT,
    STATUSTEXT_WAIT_S,
    UploadTransfer,
)

__all__ = [
    "ARDUCOPTER_RULE", "ARDUPLANE_RULE", "BOOT_BACKOFF_MAX_S", "BOOT_GRACE_S", "CAPACITY_TEXT",
    "COPTER_TYPES", "HOME_ITEM_POLICIES", "PLANE_TYPES", "PX4_FIXED_WING_RULE",
    "PX4_MULTICOPTER_RULE", "SPEED_TYPE_AIRSPEED", "SPEED_TYPE_GROUNDSPEED", "STATUSTEXT_WAIT_S",
    "ConnectionFailedError", "InvalidMissionError", "MissionAckError", "MissionTimeoutError",
    "MissionUploadError", "NoHeartbeatError", "ReadbackMismatchError", "SpeedLimitError",
    "SpeedLimitRule", "UploadOptions", "UploadResult", "UploadTransfer", "VehicleSession",
    "command_has_location", "compare_missions", "mission_for_vehicle", "sends_home_item",
    "speed_commands", "speed_limit_rule", "unstored_differences", "unstored_params",
    "StorageRules", "storage_rules", "takeoff_landing_problem", "MissionRequirementError",
    "upload_mission", "upload_missions", "validate_mission",
]
