"""The driver both protocol state machines (`transfer.UploadTransfer`,
`download.MissionDownload`) run on: receive until the machine is done, hand each
message for us to its handler and a passed deadline to the timeout handler."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from mission_export.upload.session import VehicleSession


class Machine(Protocol):
    wait_until: float

    @property
    def done(self) -> bool: ...

    def on_timeout(self) -> None: ...


def drive(session: VehicleSession, machine: Machine,
          handlers: Mapping[str, Callable[[Any], None]], stage: str) -> None:
    """Run `machine` to its end: each message from the vehicle's autopilot addressed to
    us to `handlers[message type]` (others are ignored), `machine.on_timeout()` when
    `machine.wait_until` passes without one. The session's total timeout bounds it."""
    while not machine.done:
        msg = session._recv_until(machine.wait_until, stage)
        if msg is None:
            if time.monotonic() >= machine.wait_until:
                machine.on_timeout()
            continue
        if not session._for_us(msg):
            continue
        handler = handlers.get(msg.get_type())
        if handler is not None:
            handler(msg)
