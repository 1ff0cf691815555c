"""The upload transfer (MISSION_COUNT -> MISSION_REQUEST_INT ... -> MISSION_ACK) as a state machine.

States and what moves them (mavlink.io, "Mission Protocol", upload):

    COUNTING  MISSION_COUNT sent, no item requested in this attempt yet
              timeout      -> MISSION_COUNT again (every request_timeout_s)
              NO_SPACE ack -> boot-time refusal: back off, MISSION_COUNT again
              request      -> SENDING
    SENDING   an item was sent
              timeout      -> the awaited item again (after item_timeout_s, then
                              every request_timeout_s); after `retries` re-sends or
                              2 x request_timeout_s without a request -> COUNTING
                              (restart)
              request      -> the requested item (a new seq resets the backoff)
              INVALID_SEQUENCE ack  -> stay (the vehicle re-requests what it wants)
              OPERATION_CANCELLED   -> COUNTING (the vehicle gave the transfer up)
    both      ACCEPTED ack -> DONE; any other ack -> MissionAckError
              no new seq requested for stall_timeout_s -> MissionTimeoutError

Progress is a request for a seq not yet requested in this attempt: a dead link fails
stall_timeout_s after the vehicle's last new request, and a vehicle that keeps
dropping the transfer is retried until the session's total_timeout_s. One handler
per message kind or timeout; `run` only receives and dispatches.
"""

from __future__ import annotations

import enum
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import MissionItemInt
from mission_export.mavlink_link import enum_name
from mission_export.upload.compare import ack_text, item_text
from mission_export.upload.errors import (
    InvalidMissionError,
    MissionAckError,
    MissionTimeoutError,
)
from mission_export.upload.machine import drive

if TYPE_CHECKING:
    from mission_export.upload.options import UploadOptions
    from mission_export.upload.session import VehicleSession

# A NO_SPACE refusal this soon after the first heartbeat is taken for ArduPilot's
# boot-time refusal even when the (1 Hz) heartbeat does not say BOOT any more
# (docs/calibration.md: refusals up to ~1.1 s after the first heartbeat).
BOOT_GRACE_S = 5.0
BOOT_BACKOFF_MAX_S = 2.0
STATUSTEXT_WAIT_S = 0.2  # ArduPilot's "Only N items are supported" trails the ack
CAPACITY_TEXT = re.compile(r"Only (\d+) items are supported")

STAGE = "upload"
# A vehicle that has not asked for anything for this many request timeouts after an
# item has dropped the transfer (MAVSDK's MissionRawServer gives up after ~2.5 s;
# ArduPilot re-requests every ~1 s while it still waits): start it again.
RESTART_AFTER_TIMEOUTS = 2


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
        self.requested: set[int] = set()  # in this attempt
        self.awaited: int | None = None  # the item sent last for the highest request
        self.awaited_at = 0.0  # when it was requested
        self.high_water = -1  # highest seq requested in any attempt (for messages)
        self.count_sends = 0
        self.restarts = 0
        self.resends = 0  # of the awaited item since its request
        now = time.monotonic()
        self.progress_at = now
        self.count_sent_at = now
        self.boot = _BootRetry(backoff_s=self.options.boot_retry_s)
        self.wait_until = now

    # -- driver ---------------------------------------------------------------
    def run(self) -> None:
        if self.count == 0:  # MISSION_COUNT 0 means "clear" (and wedges some vehicles)
            raise InvalidMissionError(self.session.vehicle, STAGE,
                                      "refusing to send MISSION_COUNT 0")
        wait_until_booted(self.session)
        self.progress_at = time.monotonic()
        self._send_count()
        drive(self.session, self, {"MISSION_REQUEST_INT": self.on_request,
                                   "MISSION_REQUEST": self.on_request,
                                   "MISSION_ACK": self.on_ack}, STAGE)

    @property
    def done(self) -> bool:
        return self.state is State.DONE

    # -- sends ----------------------------------------------------------------
    def _send_count(self) -> None:
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_count_encode(
            target_system, target_component, self.count, self.session.mission_type), STAGE)
        self.count_sends += 1
        self.count_sent_at = time.monotonic()
        self.wait_until = self.count_sent_at + self.options.request_timeout_s

    def _send_item(self, seq: int) -> None:
        item = self.mission[seq]
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_item_int_encode(
            target_system, target_component, seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, self.session.mission_type), STAGE)

    def _restart(self, why: str) -> None:
        """Start the transfer again: the vehicle requests from seq 0 (items it had stay
        sent; progress counts only beyond the highest seq ever requested)."""
        self.restarts += 1
        if self.restarts == 1:
            self.session.warnings.append(f"upload restarted with MISSION_COUNT: {why}")
        self.requested.clear()
        self.awaited = None
        self.resends = 0
        self.state = State.COUNTING
        self._send_count()

    # -- handlers -------------------------------------------------------------
    def on_timeout(self) -> None:
        now = time.monotonic()
        if now - self.progress_at >= self.options.stall_timeout_s:
            raise self._stalled()
        if self.state is State.COUNTING:
            self._send_count()
            return
        assert self.awaited is not None  # SENDING
        ack_only = len(self.requested) == self.count and self.awaited == self.count - 1
        if ack_only and self.resends >= 1 and self.options.verify:
            # Every item was requested and the last one re-sent: only the ack is
            # missing (lost?). The read-back settles it sooner than more re-sends.
            error = MissionTimeoutError(
                self.session.vehicle, STAGE,
                f"no MISSION_ACK after the last item ({self.count} items requested)")
            error.ack_missing = True
            raise error
        unanswered_s = now - self.awaited_at
        if not ack_only and (self.resends >= self.options.retries
                             or unanswered_s >= RESTART_AFTER_TIMEOUTS
                             * self.options.request_timeout_s):
            self._restart(f"no request for {unanswered_s:.1f} s after item {self.awaited}"
                          f" (re-sent {self.resends} times)")
            return
        self.resends += 1
        self._send_item(self.awaited)
        # after the last item an answer (the ack) comes at once or not at all
        self.wait_until = now + (2 * self.options.item_timeout_s if ack_only
                                 else resend_interval(self.options, self.resends))

    def _stalled(self) -> MissionTimeoutError:
        stall = self.options.stall_timeout_s
        hint = self.session.silence_hint()
        if self.high_water < 0:
            return MissionTimeoutError(
                self.session.vehicle, STAGE,
                f"no MISSION_REQUEST in {stall:g} s ({self.count_sends} MISSION_COUNT "
                f"sent){hint}")
        error = MissionTimeoutError(
            self.session.vehicle, STAGE,
            f"vehicle went quiet after item {self.high_water} ({self.high_water + 1} of "
            f"{self.count} items requested; no progress in {stall:g} s, "
            f"{self.restarts} restarts){hint}")
        error.ack_missing = (self.high_water == self.count - 1
                             and len(self.requested) == self.count)
        return error

    def on_request(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        seq = msg.seq
        if not 0 <= seq < self.count:
            self.session.warnings.append(
                f"vehicle requested seq {seq} of a {self.count}-item mission")
            return
        # The legacy MISSION_REQUEST is answered with MISSION_ITEM_INT too
        # (mission protocol; ArduPilot accepts it: docs/calibration.md).
        self._send_item(seq)
        newest = max(self.requested, default=-1)
        if seq in self.requested and seq < newest:
            return  # a stale (duplicated or reordered) request: answered, nothing else
        if seq not in self.requested:  # progress: a new request in this attempt
            self.requested.add(seq)
            self.resends = 0
            self.progress_at = time.monotonic()
        self.high_water = max(self.high_water, seq)
        self.awaited = seq
        self.awaited_at = time.monotonic()
        self.state = State.SENDING
        self.wait_until = time.monotonic() + (
            self.options.request_timeout_s if seq == self.count - 1
            else resend_interval(self.options, self.resends))

    def on_ack(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        result = msg.type
        if result == mavlink2.MAV_MISSION_ACCEPTED:
            if len(self.requested) < self.count and self.restarts == 0:
                self.session.warnings.append(f"vehicle accepted after requesting "
                                             f"{len(self.requested)} of {self.count} items")
            self.state = State.DONE
            return
        if result == mavlink2.MAV_MISSION_INVALID_SEQUENCE and self.state is State.SENDING:
            # Recoverable: the vehicle re-requests the item it wants
            # (mission protocol; ArduPilot acks a stray item like this).
            return
        if result == mavlink2.MAV_MISSION_OPERATION_CANCELLED and self.requested:
            # The vehicle gave the transfer up (its own timeout on a lossy link):
            # start again rather than fail; the stall clock still runs.
            self._restart("the vehicle cancelled the transfer (MAV_MISSION_OPERATION_CANCELLED)")
            return
        if result == mavlink2.MAV_MISSION_NO_SPACE and self.state is State.COUNTING:
            backoff = self._boot_refusal_backoff()
            self.session._idle(backoff, STAGE)
            self.progress_at = time.monotonic()  # refusing is answering: not a stall
            self._send_count()
            return
        last_sent = self.awaited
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


def resend_interval(options: UploadOptions, resends: int) -> float:
    """The wait for the next request after the `resends`-th re-send of an item (0: after
    its first send): item_timeout_s, then request_timeout_s. The first re-send covers a
    lost item. Silence after it means the vehicle's request for the next item was lost,
    and re-sending the item it already has does not help: the vehicle re-requests on
    its own timer (ArduPilot ~1 s, MAVSDK's MissionRawServer ~0.75 s), and MAVSDK
    restarts that timer on every datagram and ignores a duplicate item, so re-sends
    every 250 ms would keep it from ever re-requesting."""
    return options.item_timeout_s if resends == 0 else max(options.request_timeout_s,
                                                           options.item_timeout_s)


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
