"""FakeVehicle: a small misbehaving MAVLink vehicle for fault injection.

Not a replacement for a real peer (the upload tests use MAVSDK's
MissionRawServer for that): it answers the way ArduPilot SITL does in the
recorded transcripts (docs/calibration.md, copied facts below), plus faults
switched on by its config:

- asks for items with the legacy MISSION_REQUEST (ArduPilot never sends
  MISSION_REQUEST_INT on upload) and accepts MISSION_ITEM_INT answers;
- while booting refuses MISSION_COUNT with MAV_MISSION_NO_SPACE and the
  STATUSTEXT "Only 0 items are supported"; over capacity "Only 655 items ...";
- rejects items as ArduPilot does: LOCAL_NED on a located command
  UNSUPPORTED_FRAME, unknown command UNSUPPORTED, latitude beyond 90 deg
  INVALID_PARAM5_X, NaN altitude INVALID_PARAM7, DO_JUMP to 0 ERROR, an
  out-of-order item INVALID_SEQUENCE (and the upload goes on);
- re-requests every `rerequest_interval_s` and cancels after
  `upload_timeout_s` with MAV_MISSION_OPERATION_CANCELLED;
- item 0 reads back as its own home; *_INT frames read back as their plain
  twins; commands without a location read back in frame 0 with x/y/z 0;
- parameters: PARAM_REQUEST_READ / PARAM_SET by name; unknown names get no answer.

It listens on udpin:127.0.0.1:<ephemeral port> (`connection` is what the ground
station passes), runs one thread, and records what it saw for the test to check.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

ARDUPILOT = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
PX4 = mavlink2.MAV_AUTOPILOT_PX4
FIXED_WING = mavlink2.MAV_TYPE_FIXED_WING
QUADROTOR = mavlink2.MAV_TYPE_QUADROTOR

# Frames ArduPilot accepts for located commands.
GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}
PLAIN_TWIN = {5: 0, 6: 3, 11: 10}
SUPPORTED_COMMANDS = {16, 17, 18, 19, 20, 21, 22, 31, 112, 177, 178, 183, 201}


def has_location(command: int) -> bool:
    entry = mavlink2.enums["MAV_CMD"].get(command)
    return True if entry is None else bool(getattr(entry, "has_location", True))


@dataclass
class FakeVehicleConfig:
    """Behaviour of one FakeVehicle. Times in seconds."""

    autopilot: int = ARDUPILOT
    mav_type: int = FIXED_WING
    system_id: int = 1
    component_id: int = 1
    heartbeat_interval_s: float = 1.0
    boot_s: float = 0.0  # refuses uploads with NO_SPACE for this long after start
    boot_status_in_heartbeat: bool = True  # False: heartbeat says STANDBY while still refusing
    legacy_requests: bool = True  # MISSION_REQUEST (ArduPilot) or MISSION_REQUEST_INT
    rerequest_interval_s: float = 1.0
    upload_timeout_s: float = 8.0
    capacity: int = 655
    drop_first_request_for: frozenset[int] = frozenset()  # these requests are "lost" once
    drop_final_ack: bool = False  # the ACCEPTED ack of an upload is lost on the way
    ignore_missions: bool = False  # heartbeats, but never answers mission messages
    silent: bool = False  # never sends anything at all
    params: dict[str, tuple[float, int]] = field(default_factory=dict)  # name -> (value, type)
    home: tuple[int, int, float] = (-353632610, 1491652299, 584.09)  # its own home (lat, lon e7)


class FakeVehicle:
    """Run with `with FakeVehicle(config) as vehicle: ... vehicle.connection ...`."""

    def __init__(self, config: FakeVehicleConfig | None = None) -> None:
        self.config = config or FakeVehicleConfig()
        self._conn = mavutil.mavlink_connection(
            "udpin:127.0.0.1:0", source_system=self.config.system_id,
            source_component=self.config.component_id)
        self._conn.mav = mavlink2.MAVLink(self._conn, srcSystem=self.config.system_id,
                                          srcComponent=self.config.component_id)
        self._conn.first_byte = False
        self.port = self._conn.port.getsockname()[1]
        self.connection = f"udpout:127.0.0.1:{self.port}"
        self.mav = self._conn.mav
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"FakeVehicle:{self.port}",
                                        daemon=True)
        self.started_at = time.monotonic()
        # what happened, for the tests
        self.counts_received: list[int] = []
        self.items_received: list[int] = []
        self.requests_sent: list[int] = []
        self.acks_sent: list[int] = []
        self.gcs_heartbeats: list[float] = []
        self.param_sets: list[tuple[str, float]] = []
        self.clears = 0
        self.mission: list = []  # stored MISSION_ITEM_INT messages
        self.accepted_missions = 0
        # upload state
        self._uploading = False
        self._count = 0
        self._expected = 0
        self._last_activity = 0.0
        self._last_request_at = 0.0
        self._dropped: set[int] = set()
        self._staged: list = []
        self._heard_gcs = False
        self._last_heartbeat = 0.0

    # -- lifecycle -----------------------------------------------------------
    def __enter__(self) -> FakeVehicle:
        self.started_at = time.monotonic()
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        self._conn.close()

    @property
    def booting(self) -> bool:
        return time.monotonic() - self.started_at < self.config.boot_s

    # -- main loop -------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._conn.recv_match(blocking=True, timeout=0.02)
            now = time.monotonic()
            if msg is not None and msg.get_type() != "BAD_DATA":
                self._heard_gcs = True
                if not self.config.silent:
                    self._handle(msg, now)
            if self.config.silent or not self._heard_gcs:
                continue
            if now - self._last_heartbeat >= self.config.heartbeat_interval_s:
                self._send_heartbeat(now)
            if self._uploading and not self.config.ignore_missions:
                self._upload_timers(now)

    def _send(self, message) -> None:
        self.mav.send(message)

    def _send_heartbeat(self, now: float) -> None:
        self._last_heartbeat = now
        status = (mavlink2.MAV_STATE_CALIBRATING
                  if self.booting and self.config.boot_status_in_heartbeat
                  else mavlink2.MAV_STATE_STANDBY)
        self._send(self.mav.heartbeat_encode(self.config.mav_type, self.config.autopilot,
                                             0, 0, status))

    def _ack(self, result: int) -> None:
        self.acks_sent.append(result)
        self._send(self.mav.mission_ack_encode(255, 190, result, 0))

    def _text(self, text: str, severity: int = mavlink2.MAV_SEVERITY_WARNING) -> None:
        self._send(self.mav.statustext_encode(severity, text.encode()))

    def _request(self, seq: int) -> None:
        self._last_request_at = time.monotonic()
        if seq in self.config.drop_first_request_for and seq not in self._dropped:
            self._dropped.add(seq)  # lost on the way: the re-request timer sends it again
            return
        self.requests_sent.append(seq)
        if self.config.legacy_requests:
            self._send(self.mav.mission_request_encode(255, 190, seq, 0))
        else:
            self._send(self.mav.mission_request_int_encode(255, 190, seq, 0))

    def _upload_timers(self, now: float) -> None:
        if now - self._last_activity > self.config.upload_timeout_s:
            self._uploading = False
            self._text("Mission upload timeout")
            self._ack(mavlink2.MAV_MISSION_OPERATION_CANCELLED)
        elif now - self._last_request_at >= self.config.rerequest_interval_s:
            self._request(self._expected)

    # -- message handling --------------------------------------------------------
    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink2.MAV_TYPE_GCS:
                self.gcs_heartbeats.append(now)
            return
        if kind in ("PARAM_REQUEST_READ", "PARAM_SET"):
            self._handle_param(msg, kind)
            return
        if kind == "MISSION_COUNT":
            self.counts_received.append(msg.count)
        if self.config.ignore_missions:
            return
        if kind == "MISSION_COUNT":
            self._handle_count(msg, now)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._handle_item(msg, now)
        elif kind == "MISSION_REQUEST_LIST":
            self._send(self.mav.mission_count_encode(255, 190, len(self.mission), 0))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._handle_download_request(msg, kind)
        elif kind == "MISSION_CLEAR_ALL":
            self.clears += 1
            self.mission = []
            self._ack(mavlink2.MAV_MISSION_ACCEPTED)

    def _handle_count(self, msg, now: float) -> None:
        if self.booting:
            self._ack(mavlink2.MAV_MISSION_NO_SPACE)
            self._text("Only 0 items are supported")
            return
        if msg.count > self.config.capacity:
            self._ack(mavlink2.MAV_MISSION_NO_SPACE)
            self._text(f"Only {self.config.capacity} items are supported")
            return
        if msg.count == 0:
            self.mission = []
            self._ack(mavlink2.MAV_MISSION_ACCEPTED)
            return
        self._uploading = True
        self._count = msg.count
        self._expected = 0
        self._staged = list(self.mission)
        self._last_activity = now
        self._request(0)

    def _reject_reason(self, msg) -> int | None:
        if msg.command not in SUPPORTED_COMMANDS:
            return mavlink2.MAV_MISSION_UNSUPPORTED
        if has_location(msg.command) and msg.frame not in GLOBAL_FRAMES:
            return mavlink2.MAV_MISSION_UNSUPPORTED_FRAME
        if has_location(msg.command):
            lat = msg.x if msg.get_type() == "MISSION_ITEM_INT" else msg.x * 1e7
            lon = msg.y if msg.get_type() == "MISSION_ITEM_INT" else msg.y * 1e7
            if abs(lat) > 90e7:
                return mavlink2.MAV_MISSION_INVALID_PARAM5_X
            if abs(lon) > 180e7:
                return mavlink2.MAV_MISSION_INVALID_PARAM6_Y
            if math.isnan(msg.z):
                return mavlink2.MAV_MISSION_INVALID_PARAM7
        if msg.command == mavlink2.MAV_CMD_DO_JUMP and int(msg.param1) <= 0:
            return mavlink2.MAV_MISSION_ERROR
        return None

    def _handle_item(self, msg, now: float) -> None:
        self.items_received.append(msg.seq)
        if not self._uploading:
            return
        if msg.seq != self._expected:
            self._ack(mavlink2.MAV_MISSION_INVALID_SEQUENCE)
            return
        reason = self._reject_reason(msg)
        if reason is not None:
            self._uploading = False
            self._ack(reason)
            return
        self._last_activity = now
        stored = self._store_form(msg)
        if msg.seq < len(self._staged):
            self._staged[msg.seq] = stored
        else:
            self._staged.append(stored)
        self.mission = list(self._staged)  # not atomic, as ArduPilot
        self._expected += 1
        if self._expected == self._count:
            self._uploading = False
            self.mission = self._staged[: self._count]
            self.accepted_missions += 1
            if not self.config.drop_final_ack:
                self._ack(mavlink2.MAV_MISSION_ACCEPTED)
            self._text("Flight plan received", mavlink2.MAV_SEVERITY_INFO)
        else:
            self._request(self._expected)

    def _store_form(self, msg) -> dict:
        """What ArduPilot keeps of an item (and so what it reads back)."""
        if msg.get_type() == "MISSION_ITEM_INT":
            x, y = msg.x, msg.y
        else:
            x, y = round(msg.x * 1e7), round(msg.y * 1e7)
        frame = PLAIN_TWIN.get(msg.frame, msg.frame)
        z = msg.z
        if not has_location(msg.command):
            frame, x, y, z = 0, 0, 0, 0.0
        return {"frame": frame, "command": msg.command, "autocontinue": msg.autocontinue,
                "params": (msg.param1, msg.param2, msg.param3, msg.param4),
                "x": x, "y": y, "z": round(z * 100) / 100 if not math.isnan(z) else z}

    def _handle_download_request(self, msg, kind: str) -> None:
        if not 0 <= msg.seq < len(self.mission):
            self._send(self.mav.mission_count_encode(255, 190, len(self.mission), 0))
            self._ack(mavlink2.MAV_MISSION_INVALID_SEQUENCE)
            return
        item = self.mission[msg.seq]
        frame, command, x, y, z = item["frame"], item["command"], item["x"], item["y"], item["z"]
        if msg.seq == 0 and self.config.autopilot == ARDUPILOT:
            frame, command = 0, mavlink2.MAV_CMD_NAV_WAYPOINT
            x, y, z = self.config.home
        p1, p2, p3, p4 = item["params"]
        if kind == "MISSION_REQUEST_INT":
            self._send(self.mav.mission_item_int_encode(
                255, 190, msg.seq, frame, command, 0, item["autocontinue"],
                p1, p2, p3, p4, x, y, z, 0))
        else:
            self._send(self.mav.mission_item_encode(
                255, 190, msg.seq, frame, command, 0, item["autocontinue"],
                p1, p2, p3, p4, x / 1e7, y / 1e7, z, 0))

    def _handle_param(self, msg, kind: str) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.split("\x00", 1)[0]
        if name not in self.config.params:
            return  # ArduPilot and PX4 stay silent about unknown names
        value, param_type = self.config.params[name]
        if kind == "PARAM_SET":
            value = float(msg.param_value)
            if param_type not in (mavlink2.MAV_PARAM_TYPE_REAL32, mavlink2.MAV_PARAM_TYPE_REAL64):
                value = float(round(value))
            self.config.params[name] = (value, param_type)
            self.param_sets.append((name, value))
        names = list(self.config.params)
        self._send(self.mav.param_value_encode(name.encode(), value, param_type,
                                               len(names), names.index(name)))
