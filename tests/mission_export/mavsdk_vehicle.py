"""A MAVLink vehicle played by MAVSDK's MissionRawServer (a peer nobody here wrote).

Run as a subprocess by the upload tests and the upload benchmark:

    python tests/mission_export/mavsdk_vehicle.py udpin://127.0.0.1:PORT [--system-id N]

It prints one JSON object a line on stdout:
    {"event": "ready", "url": ...}               once the connection is open
    {"event": "mission", "result": "SUCCESS", "items": [{seq, frame, command, ...}, ...]}
                                                 for every upload MAVSDK reports
    {"event": "clear_all"}                       for every MISSION_CLEAR_ALL
and exits when its stdin closes (the parent died or closed it) or on SIGTERM.

`MavsdkVehicle` is the parent side: it picks a free loopback port, starts the
script, waits for "ready" and collects the events.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

_stdout_lock = threading.Lock()

SCRIPT = Path(__file__).resolve()


def free_udp_port() -> int:
    """An ephemeral loopback UDP port (bound, read, released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class MavsdkVehicle:
    """A MAVSDK vehicle subprocess on 127.0.0.1.

    mode "udpin": the vehicle listens, the ground station connects with
    `connection` = udpout:127.0.0.1:PORT (the vehicle learns it from its heartbeat).
    mode "udpout": the ground station listens on udpin:127.0.0.1:PORT and the
    vehicle sends to it.
    """

    def __init__(self, *, mode: str = "udpin", system_id: int = 1,
                 ready_timeout_s: float = 10.0, port: int | None = None) -> None:
        self.port = port or free_udp_port()
        if mode == "udpin":
            url = f"udpin://127.0.0.1:{self.port}"
            self.connection = f"udpout:127.0.0.1:{self.port}"
        elif mode == "udpout":
            url = f"udpout://127.0.0.1:{self.port}"
            self.connection = f"udpin:127.0.0.1:{self.port}"
        else:
            raise ValueError(f"mode: 'udpin' or 'udpout', got {mode!r}")
        self.url = url
        self._events: queue.Queue[dict] = queue.Queue()
        self.events: list[dict] = []
        self._proc = subprocess.Popen(
            [sys.executable, str(SCRIPT), url, "--system-id", str(system_id)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        ready = self.wait_event("ready", timeout_s=ready_timeout_s)
        if ready is None:
            self.close()
            raise RuntimeError(f"MAVSDK vehicle on {url} did not start")

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            if line.startswith("{"):  # MAVSDK's own log lines are not JSON
                self._events.put(json.loads(line))

    def wait_event(self, name: str, *, timeout_s: float = 5.0) -> dict | None:
        """The next event called `name` (earlier ones are kept in `events`)."""
        for event in self.events:
            if event["event"] == name and not event.get("_taken"):
                event["_taken"] = True
                return event
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                event = self._events.get(timeout=remaining)
            except queue.Empty:
                return None
            self.events.append(event)
            if event["event"] == name:
                event["_taken"] = True
                return event
        return None

    def kill(self) -> None:
        """SIGKILL: the vehicle loses power (its state, a transfer under way, is gone)."""
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait(timeout=5)

    def close(self) -> None:
        if self._proc.poll() is None:
            assert self._proc.stdin is not None
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=5)

    def __enter__(self) -> MavsdkVehicle:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def emit(event: dict) -> None:
    with _stdout_lock:
        sys.stdout.write(json.dumps(event) + "\n")
        sys.stdout.flush()


def float_or_none(value: float) -> float | None:
    """JSON has no NaN: report it as null."""
    return None if math.isnan(value) else value


def item_to_dict(item) -> dict:
    return {
        "seq": item.seq,
        "frame": item.frame,
        "command": item.command,
        "current": item.current,
        "autocontinue": item.autocontinue,
        "param1": float_or_none(item.param1),
        "param2": float_or_none(item.param2),
        "param3": float_or_none(item.param3),
        "param4": float_or_none(item.param4),
        "x": item.x,
        "y": item.y,
        "z": float_or_none(item.z),
        "mission_type": item.mission_type,
    }


def main(argv: list[str] | None = None) -> int:
    # imported here so that the parent side does not load MAVSDK's native library
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url", help="MAVSDK connection URL, e.g. udpin://127.0.0.1:14540")
    parser.add_argument("--system-id", type=int, default=1)
    args = parser.parse_args(argv)

    config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    config.system_id = args.system_id
    mavsdk = Mavsdk(config)
    # The server plugin must exist before the connection, or the first mission
    # messages arrive with nobody to answer them.
    mission_server = MissionRawServer(mavsdk.server_component())

    def on_mission(result, plan, _user_data) -> None:
        emit({
            "event": "mission",
            "result": result.name,
            "items": [item_to_dict(item) for item in plan.mission_items],
        })

    def on_clear(_data, _user_data) -> None:
        emit({"event": "clear_all"})

    mission_server.subscribe_incoming_mission(on_mission)
    mission_server.subscribe_clear_all(on_clear)
    result = mavsdk.add_any_connection(args.url)
    if result.name != "SUCCESS":
        emit({"event": "error", "reason": f"add_any_connection({args.url}): {result.name}"})
        return 2
    emit({"event": "ready", "url": args.url, "system_id": args.system_id})

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())

    def watch_stdin() -> None:
        sys.stdin.read()  # returns at EOF: the parent closed the pipe or died
        stop.set()

    threading.Thread(target=watch_stdin, daemon=True).start()
    stop.wait()
    mission_server.destroy()
    mavsdk.destroy()
    return 0


if __name__ == "__main__":
    sys.exit(main())
