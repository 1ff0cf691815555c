"""The read-back transfer (MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT
per item -> MISSION_ITEM_INT, our MISSION_ACK) as a state machine, with the upload's
retry policy (docs/upload.md, "Retries"):

    LISTING   MISSION_REQUEST_LIST sent; re-sent every request_timeout_s
              MISSION_COUNT -> READING (0: done)
    READING   MISSION_REQUEST_INT for the next seq sent; re-sent every item_timeout_s
              (we ask, so there is no duplicate to starve the vehicle's timer); after
              `retries` re-sends without the item -> LISTING, reading again from seq 0
              (the vehicle may have given its side up: MAVSDK answers a request for
              the same item twice, then expects a new transfer from the start)
              the item -> the next one; the last -> our MISSION_ACK, DONE
    both      an error ack -> MissionAckError (OPERATION_CANCELLED -> LISTING; in
              LISTING a generic MAV_MISSION_ERROR, the late answer to a re-sent upload
              item, is ignored and the list asked again)
              no new item (in this attempt) for stall_timeout_s -> MissionTimeoutError

A duplicated or late item (a seq already received) is ignored.
"""

from __future__ import annotations

import enum
import time
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import MissionItemInt
from mission_export.upload.compare import ack_text, item_from_message
from mission_export.upload.errors import MissionAckError, MissionTimeoutError
from mission_export.upload.machine import drive

if TYPE_CHECKING:
    from mission_export.upload.session import VehicleSession

STAGE = "readback"


class State(enum.Enum):
    LISTING = "listing"
    READING = "reading"
    DONE = "done"


class MissionDownload:
    """Reads the vehicle's mission over an open `VehicleSession`; `run()` returns it."""

    def __init__(self, session: VehicleSession) -> None:
        self.session = session
        self.options = session.options
        self.state = State.LISTING
        self.count: int | None = None
        self.items: list[MissionItemInt] = []
        self.resends = 0
        self.restarts = 0
        self.lists_sent = 0
        self.progress_at = time.monotonic()
        self.wait_until = self.progress_at

    def run(self) -> list[MissionItemInt]:
        self.progress_at = time.monotonic()
        self._send_list()
        drive(self.session, self, {"MISSION_COUNT": self.on_count,
                                   "MISSION_ITEM_INT": self.on_item,
                                   "MISSION_ITEM": self.on_item,
                                   "MISSION_ACK": self.on_ack}, STAGE)
        return self.items

    @property
    def done(self) -> bool:
        return self.state is State.DONE

    # -- sends ----------------------------------------------------------------
    def _send_list(self) -> None:
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_request_list_encode(
            target_system, target_component, self.session.mission_type), STAGE)
        self.lists_sent += 1
        self.wait_until = time.monotonic() + self.options.request_timeout_s

    def _request_next(self) -> None:
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_request_int_encode(
            target_system, target_component, len(self.items), self.session.mission_type), STAGE)
        self.wait_until = time.monotonic() + self.options.item_timeout_s

    def _finish(self) -> None:
        target_system, target_component = self.session.link.target
        self.session._send(self.session.link.mav.mission_ack_encode(
            target_system, target_component, mavlink2.MAV_MISSION_ACCEPTED,
            self.session.mission_type), STAGE)
        self.state = State.DONE

    # -- handlers -------------------------------------------------------------
    def on_timeout(self) -> None:
        if time.monotonic() - self.progress_at >= self.options.stall_timeout_s:
            raise self._stalled()
        if self.state is State.LISTING:
            self._send_list()
            return
        if self.resends >= self.options.retries:
            self.restarts += 1
            self.resends = 0
            self.items.clear()
            self.state = State.LISTING
            self._send_list()
            return
        self.resends += 1
        self._request_next()

    def _stalled(self) -> MissionTimeoutError:
        stall = self.options.stall_timeout_s
        hint = self.session.silence_hint()
        if self.count is None:
            return MissionTimeoutError(
                self.session.vehicle, STAGE,
                f"no MISSION_COUNT in {stall:g} s ({self.lists_sent} MISSION_REQUEST_LIST "
                f"sent){hint}")
        return MissionTimeoutError(
            self.session.vehicle, STAGE,
            f"no MISSION_ITEM_INT {len(self.items)} of {self.count} in {stall:g} s "
            f"({self.restarts} restarts){hint}")

    def on_count(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        if self.state is not State.LISTING and msg.count == self.count:
            return  # a duplicated or late count: the next request is on its way
        if self.count is not None and msg.count != self.count:
            # The vehicle's mission changed under us (another ground station?): start
            # over with what it has now.
            self.items.clear()
        if self.count is None:
            self.progress_at = time.monotonic()
        self.count = msg.count
        if len(self.items) >= self.count:
            self._finish()
            return
        self.state = State.READING
        self.resends = 0
        self._request_next()

    def on_item(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        if self.state is not State.READING or msg.seq != len(self.items):
            return  # duplicated, late, or unasked
        self.items.append(item_from_message(msg))
        self.progress_at = time.monotonic()
        self.resends = 0
        assert self.count is not None
        if len(self.items) == self.count:
            self._finish()
        else:
            self._request_next()

    def on_ack(self, msg) -> None:  # noqa: ANN001 (pymavlink message)
        if msg.type == mavlink2.MAV_MISSION_ACCEPTED:
            return  # a late ack of the upload
        if msg.type == mavlink2.MAV_MISSION_OPERATION_CANCELLED:
            self.state = State.LISTING  # the vehicle gave its side up: ask again
            self.items.clear()
            self._send_list()
            return
        if msg.type == mavlink2.MAV_MISSION_ERROR and self.count is None:
            # Before any MISSION_COUNT a generic error is the vehicle's late answer to a
            # re-sent item of the upload just finished (ArduPlane SITL answers a
            # MISSION_ITEM_INT it no longer expects with MAV_MISSION_ERROR), not to our
            # MISSION_REQUEST_LIST: keep asking, within the stall timeout.
            self._send_list()
            return
        what = ("MISSION_COUNT" if self.count is None
                else f"MISSION_ITEM_INT {len(self.items)}")
        raise MissionAckError(self.session.vehicle, STAGE, msg.type,
                              f"{ack_text(msg.type)} while waiting for {what}")
