"""The upload transfer (MISSION_COUNT -> MISSION_REQUEST_INT ... -> MISSION_ACK) as a state machine.

States and what moves them (mavlink.io, "Mission Protocol", upload):

    COUNTING  MISSION_COUNT sent, no item requested yet
              timeout      -> MISSION_COUNT again (at most `retries` more), else TIMEOUT
              NO_SPACE ack -> boot-time refusal: back off, MISSION_COUNT again
              request      -> SENDING
    SENDING   an item was sent
              timeout      -> the last item again (`retries` per item), else TIMEOUT
              request      -> the requested item (a new seq refills the retries)
              INVALID_SEQUENCE ack -> stay (the vehicle re-requests what it wants)
    both      ACCEPTED ack -> DONE; any other ack -> MissionAckError

One handler per message kind or timeout; `run` only receives and dispatches.
"""

from __future__ import annotations

import enum
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import MISSION_TYPE_MISSION, MissionItemInt
from mission_export.mavlink_link import enum_name
from mission_export.upload.compare import ack_text, item_text
from mission_export.upload.errors import (
    InvalidMissionError,
    MissionAckError,
    MissionTimeoutError,
)

if TYPE_CHECKING:
    from mission_export.upload.session import VehicleSession

# A NO_SPACE refusal this soon after the first heartbeat is taken for ArduPilot's
# boot-time refusal even when the (1 Hz) heartbeat does not say BOOT any more
# (docs/calibration.md: refusals up to ~1.1 s after the first heartbeat).
BOOT_GRACE_S = 5.0
BOOT_BACKOFF_MAX_S = 2.0
STATUSTEXT_WAIT_S = 0.2  # ArduPilot's "Only N items are supported" trails the ack
CAPACITY_TEXT = re.compile(r"Only (\d+) items are supported")

STAGE = "upload"


class State(enum.Enum):
    COUNTING = "counting"
    SENDING = "sending"
    DONE = "done"


@dataclass
class _BootRetry:
    """State of the retries after boot-time NO_SPACE refusals."""

    backoff_s: float
    until: float | None = None
    refusals: int = 0


class UploadTransfer:
    """One mission upload over an open `VehicleSession`; `run()` returns on ACCEPTED."""

    def __init__(self, session: VehicleSession, mission: Sequence[MissionItemInt]) -> None:
        self.session = session
        self.mission = mission
        self.count = len(mission)
        self.options = session.options
        self.state = State.COUNTING
        self.requested: set[int] = set()
        self.last_sent: int | None = None
        self.count_sends = 0
        self.count_sent_at = time.monotonic()
        self.retries_left = self.options.retries
        self.boot = _BootRetry(backoff_s=self.options.boot_retry_s)
        self.wait_until = self.count_sent_at

    # -- driver ---------------------------------------------------------------
    def run(self) -> None:
        if self.count == 0:  # MISSION_COUNT 0 means "clear" (and wedges some vehicles)
            raise InvalidMissionError(self.session.vehicle, STAGE,
                                      "refusing to send MISSION_COUNT 0")
        wait_until_booted(self.session)
        self._send_count()
        handlers = {"MISSION_REQUEST_INT": self.on_request, "MISSION_REQUEST": self.on_request,
                    "MISSION_ACK": self.on_ack}
        while self.state is not State.DONE:
            msg = self.session._recv_until(self.wait_until, STAGE)
            if msg is None:
                if time.monotonic() >= self.wait_until:
                    self.on_timeout()
                continue
            if not self.session._for_us(msg):
                continue
            handler = handlers.get(msg.get_type())
            if handler is not None:
                handler(msg)

    # -- sends ----------------------------------------------------------------
    def _send_count(self) -> None:
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_count_encode(
            target_system, target_component, self.count, MISSION_TYPE_MISSION), STAGE)
        self.count_sends += 1
        self.count_sent_at = time.monotonic()
        self.wait_until = self.count_sent_at + self.options.request_timeout_s

    def _send_item(self, seq: int) -> None:
        item = self.mission[seq]
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_item_int_encode(
            target_system, target_component, seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, MISSION_TYPE_MISSION), STAGE)

    # -- handlers -------------------------------------------------------------
    def on_timeout(self) -> None:
        if self.state is State.COUNTING:
            if self.count_sends > self.options.retries:
                raise MissionTimeoutError(
                    self.session.vehicle, STAGE,
                    f"no MISSION_REQUEST after {self.count_sends} MISSION_COUNT "
                    f"({self.options.request_timeout_s:g} s each)")
            self._send_count()
            return
        assert self.last_sent is not None  # SENDING
        if self.retries_left == 0:
            done = len(self.requested)
            error = MissionTimeoutError(
                self.session.vehicle, STAGE,
                f"vehicle went quiet after item {self.last_sent} ({done} of {self.count} "
                f"items requested, item re-sent {self.options.retries} times)")
            error.ack_missing = done == self.count and self.last_sent == self.count - 1
            raise error
        self.retries_left -= 1
        self._send_item(self.last_sent)
        self.wait_until = time.monotonic() + self.options.item_timeout_s

    def on_request(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        seq = msg.seq
        if not 0 <= seq < self.count:
            self.session.warnings.append(
                f"vehicle requested seq {seq} of a {self.count}-item mission")
            return
        if seq not in self.requested:
            self.requested.add(seq)
            self.retries_left = self.options.retries
        # The legacy MISSION_REQUEST is answered with MISSION_ITEM_INT too
        # (mission protocol; ArduPilot accepts it: docs/calibration.md).
        self._send_item(seq)
        self.last_sent = seq
        self.state = State.SENDING
        self.wait_until = time.monotonic() + (
            self.options.request_timeout_s if seq == self.count - 1
            else self.options.item_timeout_s)

    def on_ack(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        result = msg.type
        if result == mavlink2.MAV_MISSION_ACCEPTED:
            if len(self.requested) < self.count:
                self.session.warnings.append(f"vehicle accepted after requesting "
                                             f"{len(self.requested)} of {self.count} items")
            self.state = State.DONE
            return
        if result == mavlink2.MAV_MISSION_INVALID_SEQUENCE and self.state is State.SENDING:
            # Recoverable: the vehicle re-requests the item it wants
            # (mission protocol; ArduPilot acks a stray item like this).
            return
        if result == mavlink2.MAV_MISSION_NO_SPACE and self.state is State.COUNTING:
            backoff = self._boot_refusal_backoff()
            self.session._idle(backoff, STAGE)
            self.count_sends = 0
            self._send_count()
            return
        last_sent = self.last_sent
        where = (f" after {item_text(self.mission[last_sent])}" if last_sent is not None
                 else f" to MISSION_COUNT {self.count}")
        if last_sent and self.session.identity.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA:
            # ArduPilot's uploads are not atomic (docs/upload.md): say what is left
            self.session.warnings.append(
                f"ArduPilot keeps the items before seq {last_sent}: the vehicle's "
                "mission is now a mix of old and new; re-upload or clear it")
        raise MissionAckError(self.session.vehicle, STAGE, result,
                              f"{ack_text(result)}{where}", seq=last_sent)

    # -- boot-time refusals ---------------------------------------------------
    def _boot_refusal_backoff(self) -> float:
        """After a NO_SPACE to MISSION_COUNT: the backoff before trying again if the
        vehicle is (still) booting, else the MissionAckError."""
        session, boot, count = self.session, self.boot, self.count
        result = mavlink2.MAV_MISSION_NO_SPACE
        capacity = reported_capacity(session, self.count_sent_at)
        if capacity is not None and capacity > 0:
            raise MissionAckError(session.vehicle, STAGE, result,
                                  f"vehicle stores at most {capacity} items, mission has {count}")
        since_heartbeat = time.monotonic() - (session.link.first_heartbeat_at or 0.0)
        booting = capacity == 0 or session.link.booting or since_heartbeat < BOOT_GRACE_S
        now = time.monotonic()
        if boot.until is None:
            boot.until = now + self.options.boot_timeout_s
        if not booting or now + boot.backoff_s >= min(boot.until, session.deadline):
            raise MissionAckError(
                session.vehicle, STAGE, result, f"{ack_text(result)} for {count} items"
                + (" (still refusing after boot retries)" if booting else ""))
        if boot.refusals == 0:
            session.warnings.append("vehicle refused the upload with NO_SPACE while booting; "
                                    "retried with backoff")
        boot.refusals += 1
        backoff = boot.backoff_s
        boot.backoff_s = min(backoff * 2, BOOT_BACKOFF_MAX_S)
        return backoff


def wait_until_booted(session: VehicleSession) -> None:
    """While the heartbeat says BOOT / CALIBRATING, keep reading (at most boot_timeout_s)."""
    if not session.link.booting:
        return
    status = enum_name("MAV_STATE", session.link.last_status or 0, prefix="MAV_STATE_")
    started = time.monotonic()
    until = min(started + session.options.boot_timeout_s, session.deadline)
    while session.link.booting and time.monotonic() < until:
        session._recv_until(until, STAGE)
    session.warnings.append(f"vehicle was booting ({status}): waited "
                            f"{time.monotonic() - started:.1f} s before uploading")


def reported_capacity(session: VehicleSession, since: float) -> int | None:
    """N from ArduPilot's 'Only N items are supported' after `since`."""
    until = time.monotonic() + STATUSTEXT_WAIT_S
    while True:
        for at, text in session.link.status_texts:
            match = CAPACITY_TEXT.search(text)
            if at >= since and match:
                return int(match.group(1))
        if time.monotonic() >= until:
            return None
        session._recv_until(until, STAGE)
