"""Errors of the upload: each names the vehicle, the stage and a code."""

from __future__ import annotations

from collections.abc import Sequence

from mission_export.mavlink_link import enum_name


class MissionUploadError(Exception):
    """Base of every upload failure: `vehicle`, `stage`, `code`, `detail`."""

    code = "ERROR"

    def __init__(self, vehicle: str, stage: str, detail: str, *, code: str | None = None) -> None:
        if code is not None:
            self.code = code
        self.vehicle = vehicle
        self.stage = stage
        self.detail = detail
        super().__init__(f"{vehicle}: {stage}: {self.code}: {detail}")


class InvalidMissionError(MissionUploadError):
    code = "INVALID_MISSION"


class ConnectionFailedError(MissionUploadError):
    code = "CONNECTION_FAILED"


class NoHeartbeatError(MissionUploadError):
    code = "NO_HEARTBEAT"


class MissionTimeoutError(MissionUploadError, TimeoutError):
    """Retries exhausted or the total timeout reached. `ack_missing`: every item
    was requested and sent, only the final MISSION_ACK never came."""

    code = "TIMEOUT"
    ack_missing = False


class MissionAckError(MissionUploadError):
    """The vehicle answered MISSION_ACK with an error; `code` is the
    MAV_MISSION_RESULT name, `result` its number, `seq` the item it followed."""

    def __init__(self, vehicle: str, stage: str, result: int, detail: str,
                 *, seq: int | None = None) -> None:
        self.result = result
        self.seq = seq
        super().__init__(vehicle, stage, detail, code=enum_name("MAV_MISSION_RESULT", result))


class MissionRequirementError(MissionUploadError):
    """The autopilot would refuse to start this mission (PX4's MIS_TKO_LAND_REQ asks
    for a takeoff and/or a landing the mission does not have); `param` and `value`
    are what was read."""

    code = "MIS_TKO_LAND_REQ"

    def __init__(self, vehicle: str, detail: str, *, param: str, value: int) -> None:
        self.param = param
        self.value = value
        super().__init__(vehicle, "preflight", detail)


class SpeedLimitError(MissionUploadError):
    """A DO_CHANGE_SPEED lies outside the autopilot's limits.

    speeds_mps: the offending speeds; min_mps / max_mps: the limits read;
    min_param / max_param: the parameter names they came from.
    """

    code = "SPEED_OUT_OF_LIMITS"

    def __init__(self, vehicle: str, detail: str, *, speeds_mps: tuple[float, ...],
                 min_mps: float | None, max_mps: float | None,
                 min_param: str | None, max_param: str | None,
                 code: str | None = None) -> None:
        self.speeds_mps = speeds_mps
        self.min_mps = min_mps
        self.max_mps = max_mps
        self.min_param = min_param
        self.max_param = max_param
        super().__init__(vehicle, "preflight", detail, code=code)


class ReadbackMismatchError(MissionUploadError):
    """The mission read back differs from the one sent; `differences` lists them."""

    code = "READBACK_MISMATCH"

    def __init__(self, vehicle: str, differences: Sequence[str]) -> None:
        self.differences = tuple(differences)
        shown = "; ".join(self.differences[:5])
        more = f" (+{len(self.differences) - 5} more)" if len(self.differences) > 5 else ""
        super().__init__(vehicle, "readback", f"{shown}{more}")

