"""A connected vehicle (`VehicleSession`): its link, its identity and the protocol steps.

`VehicleSession.open(...)` connects and waits for the heartbeat; `upload` runs the
preflight (`speed_limits`), the transfer (`transfer.UploadTransfer`, the state
machine) and the read-back (`read_mission`: `download.MissionDownload`, compared
by `compare.compare_missions`).
Steps raise `errors.MissionUploadError` subclasses; `entry.upload_mission` turns
them into an `UploadResult`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.fence import MISSION_TYPE_FENCE, fence_differences
from mission_export.items import MISSION_TYPE_MISSION, MissionItemInt
from mission_export.mavlink_link import LinkError, MavlinkLink, VehicleIdentity
from mission_export.upload import speed_limits
from mission_export.upload.compare import (
    TAKEOFF_LANDING_PARAM,
    ack_text,
    compare_missions,
    mission_for_vehicle,
    sends_home_item,
    storage_rules,
    takeoff_landing_problem,
    unstored_differences,
    unstored_params,
    validate_mission,
)
from mission_export.upload.download import MissionDownload
from mission_export.upload.errors import (
    ConnectionFailedError,
    InvalidMissionError,
    MissionAckError,
    MissionRequirementError,
    MissionTimeoutError,
    NoHeartbeatError,
    ReadbackMismatchError,
)
from mission_export.upload.options import UploadOptions
from mission_export.upload.transfer import UploadTransfer
from mission_export.vehicle_params import read_param


class VehicleSession:
    """A connected vehicle: its link, its identity, the protocol steps.

    `VehicleSession.open(...)` connects and waits for the heartbeat; `upload`
    runs preflight, transfer and read-back. Steps raise `MissionUploadError`
    subclasses; `upload_mission` turns them into an `UploadResult`.
    """

    def __init__(self, link: MavlinkLink, vehicle: str, options: UploadOptions,
                 deadline: float) -> None:
        self.link = link
        self.vehicle = vehicle
        self.options = options
        self.deadline = deadline
        self.warnings: list[str] = []
        self.accepted = False
        self.items_sent = 0
        # which of the vehicle's stores the protocol steps address (mission or fence)
        self.mission_type = MISSION_TYPE_MISSION
        self.fence_items = 0

    @classmethod
    def open(cls, connection: str, *, vehicle: str | None = None,
             options: UploadOptions | None = None,
             deadline: float | None = None) -> VehicleSession:
        options = options or UploadOptions()
        vehicle = vehicle or connection
        if deadline is None:
            deadline = time.monotonic() + options.total_timeout_s
        try:
            link = MavlinkLink(connection, source_system=options.source_system,
                               source_component=options.source_component)
        except LinkError as exc:
            raise ConnectionFailedError(vehicle, "connect", str(exc)) from exc
        session = cls(link, vehicle, options, deadline)
        try:
            wait_s = min(options.heartbeat_timeout_s, session._remaining())
            if session.link.wait_heartbeat(wait_s) is None:
                raise NoHeartbeatError(vehicle, "heartbeat",
                                       f"no HEARTBEAT from an autopilot on {connection} "
                                       f"within {wait_s:.1f} s")
        except BaseException:
            link.close()
            raise
        return session

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> VehicleSession:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @property
    def identity(self) -> VehicleIdentity:
        assert self.link.identity is not None  # open() guarantees it
        return self.link.identity

    # -- time ----------------------------------------------------------------
    def _remaining(self) -> float:
        return self.deadline - time.monotonic()

    def _recv_until(self, wait_until: float, stage: str):  # -> message | None
        """Next message before `wait_until` (None when it passes); past the
        session deadline, a MissionTimeoutError."""
        remaining = self._remaining()
        if remaining <= 0:
            raise MissionTimeoutError(self.vehicle, stage,
                                      f"total timeout of {self.options.total_timeout_s:.1f} s "
                                      "reached")
        try:
            return self.link.recv(min(wait_until - time.monotonic(), remaining))
        except LinkError as exc:
            raise ConnectionFailedError(self.vehicle, stage, str(exc)) from exc

    def _send(self, message, stage: str) -> None:  # noqa: ANN001 (pymavlink message)
        try:
            self.link.send(message)
        except LinkError as exc:
            raise ConnectionFailedError(self.vehicle, stage, str(exc)) from exc

    def _idle(self, duration_s: float, stage: str) -> None:
        """Keep reading (heartbeats, status texts) for `duration_s`."""
        until = time.monotonic() + duration_s
        while time.monotonic() < until:
            self._recv_until(until, stage)

    def _for_us(self, msg) -> bool:  # noqa: ANN001
        """From the vehicle's autopilot component, addressed to this ground
        station (or broadcast), about missions."""
        if msg.get_srcComponent() != self.identity.component_id:
            return False
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.options.source_system):
            return False
        return getattr(msg, "mission_type", MISSION_TYPE_MISSION) == self.mission_type

    # -- steps -----------------------------------------------------------------
    def prepare(self, items: Sequence[MissionItemInt]) -> list[MissionItemInt]:
        validate_mission(items, self.vehicle)
        send_home = sends_home_item(self.identity, self.options.home_item)
        mission = mission_for_vehicle(items, send_home)
        if not mission:
            raise InvalidMissionError(self.vehicle, "validate",
                                      "mission has only the home item: nothing to upload "
                                      f"to a {self.identity.autopilot_name} autopilot "
                                      "(an empty mission would be MISSION_CLEAR_ALL)")
        return mission

    def check_takeoff_landing(self, mission: Sequence[MissionItemInt]) -> None:
        """PX4 refuses to start a mission without the takeoff and/or landing its
        MIS_TKO_LAND_REQ asks for (docs/upload.md): refuse it here, with the reason,
        rather than have it accepted and then refused at the start. Other autopilots,
        and a PX4 that does not answer for the parameter (a warning), are not checked."""
        if self.identity.autopilot != mavlink2.MAV_AUTOPILOT_PX4:
            return
        opts = self.options
        value = read_param(self.link, TAKEOFF_LANDING_PARAM, timeout_s=opts.param_timeout_s,
                           retries=opts.param_retries)
        if value is None:
            self.warnings.append(f"{TAKEOFF_LANDING_PARAM} did not answer: takeoff/landing "
                                 "requirement not checked")
            return
        problem = takeoff_landing_problem(int(round(value.value)), mission)
        if problem is not None:
            raise MissionRequirementError(
                self.vehicle, f"{TAKEOFF_LANDING_PARAM} = {int(round(value.value))} "
                f"({problem}); PX4 would accept the upload and refuse to start it. Plan "
                "with mission.end_action \"land\" (a NAV_LAND at the target), or set "
                f"{TAKEOFF_LANDING_PARAM} 0 on the vehicle",
                param=TAKEOFF_LANDING_PARAM, value=int(round(value.value)))

    def check_speed_limits(self, mission: Sequence[MissionItemInt]) -> None:
        """Refuse (SpeedLimitError) or, with `set_speed_limits`, widen the
        autopilot's limits for every DO_CHANGE_SPEED; warn what is not checked."""
        speed_limits.check_speed_limits(self.link, self.vehicle, self.options, mission,
                                        self.warnings)

    def send_mission(self, mission: Sequence[MissionItemInt]) -> None:
        """The upload transfer; returns once the vehicle answers ACCEPTED."""
        UploadTransfer(self, mission).run()

    def read_mission(self) -> list[MissionItemInt]:
        """Download the vehicle's mission (MISSION_REQUEST_LIST ... MISSION_ACK)."""
        return MissionDownload(self).run()

    def silence_hint(self) -> str:
        """What a timeout's message adds about other vehicles heard on the link."""
        others = sorted(self.link.other_systems)
        if not others:
            return ""
        names = ", ".join(str(s) for s in others)
        return (f"; heard vehicle heartbeats from system {names} instead of "
                f"{self.identity.system_id} on this link (rebooted with another system "
                "id, or another vehicle on the same link?)")

    def _request(self, message, stage: str, timeout_s: float,  # noqa: ANN001
                 wanted: Callable, what: str):  # noqa: ANN202
        """Send `message` every `timeout_s` until a `wanted` answer arrives, for at
        most stall_timeout_s."""
        started = time.monotonic()
        sends = 0
        while time.monotonic() - started < self.options.stall_timeout_s:
            self._send(message, stage)
            sends += 1
            wait_until = min(time.monotonic() + timeout_s,
                             started + self.options.stall_timeout_s)
            while time.monotonic() < wait_until:
                msg = self._recv_until(wait_until, stage)
                if msg is None or not self._for_us(msg):
                    continue
                if wanted(msg):
                    return msg
                if msg.get_type() == "MISSION_ACK" and msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                    raise MissionAckError(self.vehicle, stage, msg.type,
                                          f"{ack_text(msg.type)} while waiting for {what}")
        raise MissionTimeoutError(self.vehicle, stage,
                                  f"no {what} in {self.options.stall_timeout_s:g} s "
                                  f"({sends} requests){self.silence_hint()}")

    def clear_mission(self) -> None:
        """MISSION_CLEAR_ALL (never MISSION_COUNT 0), confirmed by MISSION_ACK."""
        target_system, target_component = self.link.target
        msg = self._request(
            self.link.mav.mission_clear_all_encode(target_system, target_component,
                                                   self.mission_type),
            "clear", self.options.request_timeout_s,
            lambda m: m.get_type() == "MISSION_ACK", "MISSION_ACK")
        if msg.type != mavlink2.MAV_MISSION_ACCEPTED:  # pragma: no cover - _request raises
            raise MissionAckError(self.vehicle, "clear", msg.type, ack_text(msg.type))

    def upload_fence(self, items: Sequence[MissionItemInt]) -> bool:
        """The fence (mission_type FENCE items, mission_export.fence) through the same
        transfer, then (if asked) read back and compared; True when verified."""
        self.mission_type = MISSION_TYPE_FENCE
        try:
            UploadTransfer(self, list(items)).run()
            self.fence_items = len(items)
            if not self.options.verify:
                return False
            differences = fence_differences(items, self.read_mission())
            if differences:
                raise ReadbackMismatchError(self.vehicle, ["fence: " + d for d in differences])
            return True
        finally:
            self.mission_type = MISSION_TYPE_MISSION

    def upload(self, items: Sequence[MissionItemInt]) -> tuple[int, bool]:
        """Preflight, transfer and (if asked) read-back; (items sent, verified)."""
        mission = self.prepare(items)
        if self.options.check_speed_limits or self.options.set_speed_limits:
            self.check_speed_limits(items)  # seq as in the file, whatever is uploaded
        self.check_takeoff_landing(mission)
        skip_home = sends_home_item(self.identity, self.options.home_item)
        read_back = None
        try:
            self.send_mission(mission)
        except MissionTimeoutError as error:
            # Only the final ack is missing (lost on the way?): the read-back decides.
            if not (error.ack_missing and self.options.verify):
                raise
            read_back = self.read_mission()
            if compare_missions(mission, read_back, skip_home=skip_home,
                                unstored=unstored_params(self.identity)):
                raise
            self.warnings.append("no MISSION_ACK after the last item, but the read-back "
                                 "shows the whole mission stored")
        self.accepted = True
        self.items_sent = len(mission)
        if not self.options.verify:
            return len(mission), False
        rules = storage_rules(self.identity)
        if read_back is None:
            read_back = self.read_mission()
        differences = compare_missions(mission, read_back, skip_home=skip_home,
                                       unstored=rules.unstored)
        if differences:
            raise ReadbackMismatchError(self.vehicle, differences)
        lost = unstored_differences(mission, read_back, rules.unstored)
        if lost:
            self.warnings.append(
                f"not stored by {self.identity.autopilot_name} {self.identity.type_name} "
                f"({rules.instead}): {', '.join(lost)}")
        return len(mission), True

