"""One MAVLink link to one vehicle: open, heartbeat both ways, send, receive.

A `MavlinkLink` owns a pymavlink connection and a background thread that sends
the ground station's own HEARTBEAT at 1 Hz from the moment the link opens, so a
vehicle listening on `udpin` learns where the ground station is. Everything else
(mission transfer, parameters) runs on the caller's thread through `send` and
`recv`; sends from both threads are serialised by a lock.

The link always speaks MAVLink 2 with its own parser object instead of
pymavlink's process-global dialect switch (`MAVLINK20` in the environment),
which is not safe with several links in several threads.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

GCS_HEARTBEAT_PERIOD_S = 1.0  # MAVLink heartbeat microservice: 1 Hz

# Connection string prefixes pymavlink understands and that reach a live vehicle
# (not a log file). Anything else must look like a serial device.
NETWORK_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")
SERIAL_PREFIXES = ("/dev/", "COM", "com")
DEFAULT_SERIAL_BAUD = 57600

# Vehicle states in which ArduPilot refuses mission uploads (docs/calibration.md: NO_SPACE
# while the heartbeat says BOOT or CALIBRATING).
BOOTING_STATES = frozenset({mavlink2.MAV_STATE_BOOT, mavlink2.MAV_STATE_CALIBRATING})

# MAV_TYPE values of components that are not the vehicle (by number: names vary
# across pymavlink versions): GCS, onboard computer, gimbal, ADS-B, camera,
# charging station, FLARM, servo, remote ID, battery, parachute, log, OSD, IMU,
# GPS, winch, illuminator, gripper.
NOT_A_VEHICLE_TYPES = frozenset({6, 18, 26, 27, 30, 31, 32, 33, 34, 36, 37, 38, 39, 40, 41,
                                 42, 44, 48})


class LinkError(Exception):
    """The connection string is unusable or the transport failed."""


@dataclass(frozen=True)
class VehicleIdentity:
    """What the vehicle's HEARTBEAT says about it.

    system_id / component_id: the MAVLink address to target.
    autopilot: MAV_AUTOPILOT value; mav_type: MAV_TYPE value;
    system_status: MAV_STATE at the time of the heartbeat.
    """

    system_id: int
    component_id: int
    autopilot: int
    mav_type: int
    system_status: int

    @property
    def autopilot_name(self) -> str:
        """'ardupilotmega', 'px4', 'generic', ... (MAV_AUTOPILOT without its prefix)."""
        return enum_name("MAV_AUTOPILOT", self.autopilot, prefix="MAV_AUTOPILOT_").lower()

    @property
    def type_name(self) -> str:
        """'fixed_wing', 'quadrotor', 'generic', ... (MAV_TYPE without its prefix)."""
        return enum_name("MAV_TYPE", self.mav_type, prefix="MAV_TYPE_").lower()


def enum_name(enum: str, value: int, *, prefix: str = "") -> str:
    """MAVLink enum entry name, e.g. enum_name('MAV_MISSION_RESULT', 12) ->
    'MAV_MISSION_INVALID_PARAM7'; unknown values read as '<enum>_<value>'."""
    entry = mavlink2.enums.get(enum, {}).get(value)
    name = entry.name if entry is not None else f"{enum}_{value}"
    return name[len(prefix):] if prefix and name.startswith(prefix) else name


def parse_connection(connection: str) -> tuple[str, int]:
    """Split a connection string into pymavlink's device and a baud rate.

    Network: 'udpin:HOST:PORT', 'udpout:HOST:PORT', 'tcp:HOST:PORT', ...
    Serial: '/dev/ttyACM0' or '/dev/ttyACM0,115200' (baud after a comma).
    """
    text = connection.strip()
    if text.startswith(NETWORK_PREFIXES):
        host_port = text.split(":", 1)[1]
        host, sep, port = host_port.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
            raise LinkError(f"connection {connection!r}: expected SCHEME:HOST:PORT")
        return text, DEFAULT_SERIAL_BAUD
    if text.startswith(SERIAL_PREFIXES):
        device, _, baud = text.partition(",")
        if baud and not baud.isdigit():
            raise LinkError(f"connection {connection!r}: baud rate {baud!r} is not a number")
        return device, int(baud) if baud else DEFAULT_SERIAL_BAUD
    raise LinkError(
        f"connection {connection!r}: expected udpin:/udpout:/udp:/tcp:/tcpin:HOST:PORT "
        "or a serial device such as /dev/ttyACM0[,BAUD]"
    )


def is_vehicle_heartbeat(msg: mavlink2.MAVLink_message) -> bool:
    """A HEARTBEAT from a vehicle's autopilot (not a ground station, camera, gimbal, ...
    nor a component without an autopilot)."""
    return (msg.type not in NOT_A_VEHICLE_TYPES
            and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID)


class MavlinkLink:
    """A MAVLink 2 link to one vehicle with the ground station's heartbeat running.

    Use as a context manager; `close()` stops the heartbeat thread and closes the
    socket. `identity` is set by `wait_heartbeat`; `recv` then only returns
    messages from that vehicle.
    """

    def __init__(self, connection: str, *, source_system: int = 255,
                 source_component: int = 190) -> None:
        device, baud = parse_connection(connection)
        self.connection = connection
        self.source_system = source_system
        self.source_component = source_component
        try:
            # retries bounds pymavlink's own TCP connect loop (1 s per retry)
            self._conn = mavutil.mavlink_connection(
                device, baud=baud, source_system=source_system,
                source_component=source_component, retries=1, autoreconnect=False)
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {connection!r}: {exc}") from exc
        self._conn.mav = mavlink2.MAVLink(self._conn, srcSystem=source_system,
                                          srcComponent=source_component)
        self._conn.mav.robust_parsing = True
        self._conn.WIRE_PROTOCOL_VERSION = "2.0"
        self._conn.first_byte = False  # keep pymavlink from swapping the parser
        self.mav = self._conn.mav  # message encoders (mav.mission_count_encode(...))
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self.identity: VehicleIdentity | None = None
        self.last_status: int | None = None
        self.first_heartbeat_at: float | None = None
        self.status_texts: list[tuple[float, str]] = []
        # Vehicles heard on this link that are not the target (system id -> last time):
        # the target rebooted with another id, or another vehicle shares the link.
        self.other_systems: dict[int, float] = {}
        self._heartbeat_thread = threading.Thread(
            target=self._heartbeat_loop, name=f"gcs-heartbeat {connection}", daemon=True)
        self._heartbeat_thread.start()

    # -- lifecycle ---------------------------------------------------------
    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._heartbeat_thread.join(timeout=2 * GCS_HEARTBEAT_PERIOD_S)
        with self._send_lock:
            self._conn.close()

    def _heartbeat_loop(self) -> None:
        while not self._stop.is_set():
            self.send(self.mav.heartbeat_encode(
                mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink2.MAV_STATE_ACTIVE))
            self._stop.wait(GCS_HEARTBEAT_PERIOD_S)

    # -- I/O ---------------------------------------------------------------
    def send(self, message: mavlink2.MAVLink_message) -> None:
        """Send one message (thread-safe). A send on a closed link is dropped."""
        with self._send_lock:
            if self._stop.is_set() and threading.current_thread() is self._heartbeat_thread:
                return
            try:
                self.mav.send(message)
            except OSError as exc:
                raise LinkError(f"{self.connection}: send failed: {exc}") from exc

    def recv(self, timeout_s: float) -> mavlink2.MAVLink_message | None:
        """The next message from the identified vehicle within `timeout_s`, else None.

        HEARTBEAT and STATUSTEXT are returned too (after their bookkeeping), so
        a caller waiting on a deadline sees time pass.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                msg = self._conn.recv_match(blocking=True, timeout=remaining)
            except OSError as exc:
                raise LinkError(f"{self.connection}: receive failed: {exc}") from exc
            if msg is None:
                return None
            if msg.get_type() == "BAD_DATA":
                continue
            if self.identity is not None and msg.get_srcSystem() != self.identity.system_id:
                if msg.get_type() == "HEARTBEAT" and is_vehicle_heartbeat(msg):
                    self.other_systems[msg.get_srcSystem()] = time.monotonic()
                continue
            self._note(msg)
            return msg

    def _note(self, msg: mavlink2.MAVLink_message) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and self.identity is not None and (
                msg.get_srcComponent() == self.identity.component_id):
            self.last_status = msg.system_status
        elif kind == "STATUSTEXT":
            self.status_texts.append((time.monotonic(), msg.text))

    def wait_heartbeat(self, timeout_s: float) -> VehicleIdentity | None:
        """Wait for a HEARTBEAT from a vehicle (not a ground station, camera,
        gimbal, ... nor a component without an autopilot) and target it. None on
        timeout. One vehicle per link: the first one heard is the target."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            msg = self.recv(remaining)
            if msg is None:
                return None
            if msg.get_type() != "HEARTBEAT":
                continue
            if not is_vehicle_heartbeat(msg):
                continue
            self.identity = VehicleIdentity(
                system_id=msg.get_srcSystem(), component_id=msg.get_srcComponent(),
                autopilot=msg.autopilot, mav_type=msg.type, system_status=msg.system_status)
            self.last_status = msg.system_status
            self.first_heartbeat_at = time.monotonic()
            return self.identity
        return None

    @property
    def target(self) -> tuple[int, int]:
        """(target_system, target_component) for addressed messages."""
        if self.identity is None:
            raise LinkError(f"{self.connection}: no vehicle identified yet")
        return self.identity.system_id, self.identity.component_id

    @property
    def booting(self) -> bool:
        """The vehicle's latest heartbeat says BOOT or CALIBRATING."""
        return self.last_status in BOOTING_STATES
