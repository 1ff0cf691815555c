"""A lossy radio link for tests (fault injection): a UDP proxy on 127.0.0.1 between the
ground station and a vehicle that drops, duplicates, reorders and delays datagrams.

    with MavsdkVehicle() as vehicle, LossyLink(vehicle.port, Faults(drop=0.2)) as link:
        upload_mission(link.connection, items)      # udpout:127.0.0.1:<proxy port>

The vehicle listens (`udpin`) on `vehicle_port`; the ground station sends to the
proxy's port; the proxy forwards each datagram (one MAVLink packet) to the other side
from its own socket, with each direction's faults applied independently, and learns
the ground station's address from its first datagram. `faults` can be changed while
it runs (`link.set_faults(Faults(drop=1.0))` cuts the link). The random draws come from
a seeded generator: the same seed gives the same decisions in the same order.
"""

from __future__ import annotations

import heapq
import random
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field

MAX_DATAGRAM = 65535


@dataclass(frozen=True)
class Faults:
    """What happens to each datagram, per direction.

    drop: probability it is lost. duplicate: probability it is delivered twice (the
    copy `dup_delay_s` later). reorder: probability it is held back and sent after the
    next datagram in the same direction (or after `hold_s` if none follows).
    delay_s: (min, max) uniform delivery delay added to every datagram.
    """

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: tuple[float, float] = (0.0, 0.0)
    dup_delay_s: float = 0.005
    hold_s: float = 0.05


@dataclass
class LinkStats:
    """Datagrams seen and what was done to them, per direction ('up' = to the vehicle)."""

    received: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    dropped: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    duplicated: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    reordered: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})


class LossyLink:
    """The proxy: `connection` is what the ground station opens."""

    def __init__(self, vehicle_port: int, faults: Faults | None = None, *,
                 seed: int = 0, host: str = "127.0.0.1") -> None:
        self.vehicle_addr = (host, vehicle_port)
        self._faults = {"up": faults or Faults(), "down": faults or Faults()}
        self._rng = random.Random(seed)
        self.stats = LinkStats()
        # (time, direction, datagram, what happened) for every datagram, to explain a failure
        self.trace: list[tuple[float, str, bytes, str]] = []
        self._gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._gcs_side.bind((host, 0))
        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind((host, 0))
        self.port = self._gcs_side.getsockname()[1]
        self.connection = f"udpout:{host}:{self.port}"
        self._gcs_addr: tuple[str, int] | None = None
        self._lock = threading.Lock()
        self._queue: list[tuple[float, int, str, bytes]] = []  # (due, order, direction, data)
        self._order = 0
        self._held: dict[str, tuple[float, bytes] | None] = {"up": None, "down": None}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-link", daemon=True)
        self._thread.start()

    def set_faults(self, faults: Faults, direction: str | None = None) -> None:
        """Change the faults of one direction ('up', 'down') or both."""
        with self._lock:
            for d in ([direction] if direction else ["up", "down"]):
                self._faults[d] = faults

    def set_vehicle_port(self, port: int) -> None:
        """Forward to another vehicle port from now on (a vehicle restarted elsewhere)."""
        with self._lock:
            self.vehicle_addr = (self.vehicle_addr[0], port)

    # -- forwarding -------------------------------------------------------------------
    def _schedule(self, direction: str, data: bytes, now: float) -> None:
        faults = self._faults[direction]
        rng = self._rng
        self.stats.received[direction] += 1
        if rng.random() < faults.drop:
            self.stats.dropped[direction] += 1
            self.trace.append((now, direction, data, "dropped"))
            return
        self.trace.append((now, direction, data, "passed"))
        delay = rng.uniform(*faults.delay_s) if faults.delay_s[1] > 0 else 0.0
        copies = [now + delay]
        if rng.random() < faults.duplicate:
            self.stats.duplicated[direction] += 1
            copies.append(now + delay + faults.dup_delay_s)
        held = self._held[direction]
        if held is not None:  # the held datagram goes right after this one
            copies_held = held[1]
            self._held[direction] = None
            for due in copies:
                self._push(due, direction, data)
            self._push(copies[0] + 1e-4, direction, copies_held)
            return
        if rng.random() < faults.reorder:
            self.stats.reordered[direction] += 1
            self._held[direction] = (now + faults.hold_s, data)
            return
        for due in copies:
            self._push(due, direction, data)

    def _push(self, due: float, direction: str, data: bytes) -> None:
        self._order += 1
        heapq.heappush(self._queue, (due, self._order, direction, data))

    def _deliver(self, direction: str, data: bytes) -> None:
        try:
            if direction == "up":
                self._vehicle_side.sendto(data, self.vehicle_addr)
            elif self._gcs_addr is not None:
                self._gcs_side.sendto(data, self._gcs_addr)
        except OSError:
            pass  # a vehicle not listening (restarting): the datagram is lost, as on air

    def _run(self) -> None:
        selector = selectors.DefaultSelector()
        selector.register(self._gcs_side, selectors.EVENT_READ, "up")
        selector.register(self._vehicle_side, selectors.EVENT_READ, "down")
        try:
            while not self._stop.is_set():
                with self._lock:
                    now = time.monotonic()
                    for direction, held in self._held.items():
                        if held is not None and held[0] <= now:
                            self._held[direction] = None
                            self._push(now, direction, held[1])
                    due = []
                    while self._queue and self._queue[0][0] <= now:
                        due.append(heapq.heappop(self._queue))
                    next_due = self._queue[0][0] if self._queue else now + 0.02
                for _due, _order, direction, data in due:
                    self._deliver(direction, data)
                timeout = max(0.0, min(next_due - time.monotonic(), 0.02))
                for key, _mask in selector.select(timeout):
                    sock = key.fileobj
                    try:
                        data, addr = sock.recvfrom(MAX_DATAGRAM)
                    except OSError:
                        continue
                    with self._lock:
                        if key.data == "up":
                            self._gcs_addr = addr
                        self._schedule(key.data, data, time.monotonic())
        finally:
            selector.close()

    def messages(self) -> list[tuple[float, str, object, str]]:
        """The trace decoded as MAVLink: (time, direction, message, fate)."""
        from pymavlink.dialects.v20 import ardupilotmega as mavlink2

        parsers = {"up": mavlink2.MAVLink(None), "down": mavlink2.MAVLink(None)}
        for parser in parsers.values():
            parser.robust_parsing = True
        with self._lock:
            trace = list(self.trace)
        out = []
        for at, direction, data, fate in trace:
            for msg in parsers[direction].parse_buffer(data) or []:
                out.append((at, direction, msg, fate))
        return out

    def describe(self, limit: int = 80) -> str:
        """The last mission messages through the link, one a line (for failure messages)."""
        lines = []
        for at, direction, msg, fate in self.messages():
            kind = msg.get_type()
            if kind.startswith("MISSION"):
                seq = getattr(msg, "seq", getattr(msg, "count", ""))
                extra = f" type={msg.type}" if kind == "MISSION_ACK" else ""
                lines.append(f"{at:.3f} {direction:4} {fate:7} {kind} {seq}{extra}")
        return "\n".join(lines[-limit:])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._gcs_side.close()
        self._vehicle_side.close()

    def __enter__(self) -> LossyLink:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
