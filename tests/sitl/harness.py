"""Software-in-the-loop autopilots for the tests and the bench scripts: the parts that do
not depend on the autopilot.

- `sitl_dir()` / `missing_binaries()`: where the SITL binaries are (`GCS_PLANNER_SITL_DIR`,
  default `<repo>/../shared/sitl`, then `/work/shared/sitl`) and why a test must skip.
- `InstanceSlot` / `claim_slot()`: a free instance number, held by a lock file for as long
  as the instance lives, with its ports checked free (several test runs and helpers share
  one machine).
- `SitlProcess`: one autopilot process in its own session and working directory; always
  stopped (`stop()`, context manager, finalizer, and a parent-death signal on Linux).
- `MavLink`: one MAVLink connection that records what the vehicle reports in SIMULATED
  time (`time_boot_ms`), sends commands and waits for their acks, all with bounded waits.
- `run_upload()`: the real `gcs-planner upload` command as a subprocess.

Every wait here is bounded by a wall-clock timeout; every measured time is simulated time.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavutil

ROOT = Path(__file__).resolve().parents[2]
SITL_DIR_ENV = "GCS_PLANNER_SITL_DIR"
FALLBACK_SITL_DIR = Path("/work/shared/sitl")
# Instance numbers this process may use, "LO-HI" inclusive (helpers sharing a machine
# give each other disjoint ranges; the lock files and port checks catch the rest).
INSTANCES_ENV = "GCS_PLANNER_SITL_INSTANCES"
DEFAULT_INSTANCES = range(0, 20)
LOCK_DIR = Path(tempfile.gettempdir()) / "gcs-planner-sitl-locks"


def sitl_dir() -> Path:
    """The SITL directory: `GCS_PLANNER_SITL_DIR` if set, else `<repo>/../shared/sitl`
    if it exists, else `/work/shared/sitl` (which may not exist either)."""
    env = os.environ.get(SITL_DIR_ENV)
    if env:
        return Path(env).expanduser().resolve()
    default = (ROOT.parent / "shared" / "sitl").resolve()
    return default if default.is_dir() else FALLBACK_SITL_DIR


def missing_binaries(names: Iterable[str]) -> str | None:
    """None when every named executable is in `sitl_dir()`, else the reason to skip."""
    where = sitl_dir()
    missing = [n for n in names if not os.access(where / n, os.X_OK)]
    if not missing:
        return None
    return (f"SITL binaries {', '.join(missing)} not found in {where} "
            f"(set {SITL_DIR_ENV} to the directory holding them)")


def instance_range() -> range:
    text = os.environ.get(INSTANCES_ENV)
    if not text:
        return DEFAULT_INSTANCES
    try:
        lo, _, hi = text.partition("-")
        r = range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise ValueError(f"{INSTANCES_ENV}={text!r}: expected LO-HI, e.g. 0-19") from None
    if not r:
        raise ValueError(f"{INSTANCES_ENV}={text!r}: empty range")
    return r


def port_free(port: int, kind: int = socket.SOCK_STREAM) -> bool:
    """True when `port` can be bound on all interfaces (SITL binds 0.0.0.0)."""
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


@dataclass
class InstanceSlot:
    """An instance number held (lock file) until `release()`."""

    number: int
    _fd: int | None = field(default=None, repr=False)

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._fd, fcntl.LOCK_UN)
                os.close(self._fd)
            self._fd = None


def claim_slot(ports_of: Callable[[int], Sequence[tuple[int, int]]],
               candidates: Iterable[int] | None = None) -> InstanceSlot:
    """The first instance number of `candidates` (default `instance_range()`) whose lock
    is free and whose ports `ports_of(n)` -> [(port, SOCK_STREAM | SOCK_DGRAM)] all bind.
    Raises RuntimeError when none is."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    tried = list(candidates if candidates is not None else instance_range())
    for n in tried:
        fd = os.open(LOCK_DIR / f"instance-{n}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                continue
            raise
        if all(port_free(p, k) for p, k in ports_of(n)):
            return InstanceSlot(n, fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
    raise RuntimeError(f"no free SITL instance number among {tried[0]}..{tried[-1]} "
                       f"(locks in {LOCK_DIR}, or their ports are taken); set {INSTANCES_ENV}")


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # runs in the child between fork and exec
    with contextlib.suppress(Exception):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def _stop_process(proc: subprocess.Popen, grace_s: float) -> None:
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5.0)


class SitlProcess:
    """One autopilot process: its own session (killed as a group), its own working
    directory (removed on stop unless `keep_dir`), its instance slot released on stop.
    Stopped by `stop()`, on leaving a `with`, when garbage collected, and (Linux) when the
    Python process dies."""

    def __init__(self, argv: Callable[[Path], Sequence[str]], slot: InstanceSlot, *,
                 label: str, env: dict[str, str] | None = None, keep_dir: bool = False) -> None:
        """argv(workdir) -> the command line (it may write files into workdir first).
        The slot is released when the process stops (or if it cannot start)."""
        self.slot = slot
        self.label = label
        self._tmp = tempfile.TemporaryDirectory(prefix=f"sitl-{label}-")
        self.workdir = Path(self._tmp.name)
        self.log_path = self.workdir / "sitl.log"
        self.keep_dir = keep_dir
        try:
            command = list(argv(self.workdir))
            log = open(self.log_path, "wb")  # noqa: SIM115 - the child owns it, closed below
        except BaseException:
            slot.release()
            self._tmp.cleanup()
            raise
        try:
            self.proc = subprocess.Popen(
                command, cwd=self.workdir, stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, start_new_session=True,
                env={**os.environ, **(env or {})},
                preexec_fn=_die_with_parent if sys.platform == "linux" else None)
        except BaseException:
            slot.release()
            self._tmp.cleanup()
            raise
        finally:
            log.close()
        self._finalizer = weakref.finalize(self, _cleanup, self.proc, slot, self._tmp,
                                           keep_dir)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def stop(self) -> None:
        self._finalizer()

    def __enter__(self) -> SitlProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _cleanup(proc: subprocess.Popen, slot: InstanceSlot, tmp: tempfile.TemporaryDirectory,
             keep_dir: bool) -> None:
    try:
        _stop_process(proc, grace_s=3.0)
    finally:
        slot.release()
        if not keep_dir:
            with contextlib.suppress(OSError):
                tmp.cleanup()


class SitlError(RuntimeError):
    """A SITL step that failed or timed out; the message names the vehicle and step."""


@dataclass(frozen=True)
class PositionSample:
    """GLOBAL_POSITION_INT in SI units; t_s: simulated seconds since boot."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float


@dataclass(frozen=True)
class HudSample:
    """VFR_HUD (it has no timestamp: t_s is the last simulated time seen before it)."""

    t_s: float
    airspeed_mps: float
    groundspeed_mps: float
    throttle_pct: float
    alt_amsl_m: float


@dataclass
class FlightLog:
    """What one vehicle reported, times in simulated seconds since its boot.

    reached_s: mission seq -> time of MISSION_ITEM_REACHED (midpoint of the timestamped
    messages around it). current: (t, seq) each time MISSION_CURRENT changes.
    started_s: the flight's t = 0 (set by the flight procedure).
    """

    positions: list[PositionSample] = field(default_factory=list)
    hud: list[HudSample] = field(default_factory=list)
    reached_s: dict[int, float] = field(default_factory=dict)
    current: list[tuple[float, int]] = field(default_factory=list)
    statustext: list[tuple[float, str]] = field(default_factory=list)
    started_s: float | None = None

    def since_start(self, t_s: float) -> float:
        if self.started_s is None:
            raise SitlError("the flight has no start time")
        return t_s - self.started_s


def wait_tcp_port(host: str, port: int, wall_s: float, *, label: str) -> None:
    """Until something accepts on host:port (SITL listens a moment after it starts);
    the probe connection is closed at once."""
    deadline = time.monotonic() + wall_s
    while True:
        try:
            with socket.create_connection((host, port), timeout=1.0):
                return
        except OSError as exc:
            if time.monotonic() > deadline:
                raise SitlError(f"{label}: nothing listens on {host}:{port} after "
                                f"{wall_s:.0f} s: {exc}") from exc
            time.sleep(0.1)


class MavLink:
    """A ground-station MAVLink connection to one SITL vehicle, pumped by its caller.

    Every `pump`/`wait_*` reads and records messages (FlightLog) for at most the given
    wall-clock time; times recorded are simulated (`time_boot_ms`).
    """

    def __init__(self, connection: str, *, label: str, connect_timeout_s: float = 20.0,
                 source_system: int = 255, source_component: int = 190) -> None:
        self.label = label
        self.connection = connection
        if connection.startswith("tcp:"):
            host, _, port = connection[4:].rpartition(":")
            wait_tcp_port(host, int(port), connect_timeout_s, label=label)
        try:
            self.mav = mavutil.mavlink_connection(
                connection, source_system=source_system, source_component=source_component,
                autoreconnect=False)
        except OSError as exc:
            raise SitlError(f"{label}: cannot connect to {connection}: {exc}") from exc
        self.log = FlightLog()
        self.sim_time_s: float | None = None
        self.target_system = 1
        self.target_component = 1
        self.heartbeat = None
        self._pending_reached: list[tuple[int, float | None]] = []
        self._last_hb_sent = 0.0
        self._last_current: int | None = None

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.mav.close()

    # -- receiving ---------------------------------------------------------------------

    def _record(self, msg: object) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        t_ms = getattr(msg, "time_boot_ms", None)
        if t_ms is not None and kind != "HEARTBEAT":
            t = t_ms / 1000.0
            if self._pending_reached:
                for seq, before in self._pending_reached:
                    self.log.reached_s[seq] = t if before is None else 0.5 * (before + t)
                self._pending_reached.clear()
            self.sim_time_s = t
        if kind == "HEARTBEAT":
            if msg.type != mavutil.mavlink.MAV_TYPE_GCS and \
                    msg.autopilot != mavutil.mavlink.MAV_AUTOPILOT_INVALID:
                self.heartbeat = msg
                self.target_system = msg.get_srcSystem()
                self.target_component = msg.get_srcComponent()
        elif kind == "GLOBAL_POSITION_INT":
            self.log.positions.append(PositionSample(
                msg.time_boot_ms / 1000.0, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0,
                msg.relative_alt / 1000.0, msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0))
        elif kind == "VFR_HUD" and self.sim_time_s is not None:
            self.log.hud.append(HudSample(self.sim_time_s, msg.airspeed, msg.groundspeed,
                                          float(msg.throttle), msg.alt))
        elif kind == "MISSION_ITEM_REACHED":
            if msg.seq not in self.log.reached_s:
                self._pending_reached.append((msg.seq, self.sim_time_s))
        elif kind == "MISSION_CURRENT" and self.sim_time_s is not None:
            if msg.seq != self._last_current:
                self._last_current = msg.seq
                self.log.current.append((self.sim_time_s, msg.seq))
        elif kind == "STATUSTEXT":
            self.log.statustext.append((self.sim_time_s or 0.0, msg.text))

    def _heartbeat(self) -> None:
        now = time.monotonic()
        if now - self._last_hb_sent >= 1.0:
            self._last_hb_sent = now
            self.mav.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                        mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def pump(self, wall_s: float, until: Callable[[object], bool] | None = None) -> object:
        """Read messages for up to `wall_s` seconds; return the first for which
        `until(msg)` is true (None if none)."""
        deadline = time.monotonic() + wall_s
        while True:
            self._heartbeat()
            left = deadline - time.monotonic()
            if left <= 0.0:
                return None
            try:
                msg = self.mav.recv_match(blocking=True, timeout=min(left, 0.2))
            except (OSError, ConnectionError) as exc:
                raise SitlError(f"{self.label}: link lost: {exc}") from exc
            if msg is None:
                continue
            self._record(msg)
            if until is not None and until(msg):
                return msg

    def wait_heartbeat(self, wall_s: float = 30.0) -> object:
        if self.heartbeat is not None:
            return self.heartbeat
        self.pump(wall_s, lambda m: self.heartbeat is not None)
        if self.heartbeat is None:
            raise SitlError(f"{self.label}: no autopilot HEARTBEAT within {wall_s:.0f} s")
        return self.heartbeat

    def wait_sim_time(self, wall_s: float = 30.0) -> float:
        """The current simulated time (waits for a first timestamped message)."""
        if self.sim_time_s is None:
            self.pump(wall_s, lambda m: self.sim_time_s is not None)
        if self.sim_time_s is None:
            raise SitlError(f"{self.label}: no timestamped message within {wall_s:.0f} s")
        return self.sim_time_s

    # -- sending -----------------------------------------------------------------------

    def command(self, command: int, params: Sequence[float] = (), *, wall_s: float = 5.0,
                retries: int = 3) -> int:
        """COMMAND_LONG, re-sent on silence; returns the COMMAND_ACK result (MAV_RESULT)."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(retries + 1):
            self.mav.mav.command_long_send(self.target_system, self.target_component,
                                           command, attempt, *p)
            ack = self.pump(wall_s / (retries + 1), lambda m: m.get_type() == "COMMAND_ACK"
                            and m.command == command)
            if ack is not None:
                return int(ack.result)
        raise SitlError(f"{self.label}: no COMMAND_ACK for command {command} "
                        f"within {wall_s:.0f} s")

    def set_message_interval(self, message_id: int, rate_hz: float) -> int:
        interval_us = -1 if rate_hz <= 0 else int(round(1e6 / rate_hz))
        return self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                            (message_id, interval_us))

    def set_param(self, name: str, value: float, *, wall_s: float = 5.0) -> float:
        """PARAM_SET confirmed by the PARAM_VALUE echo (within float32 rounding)."""
        for _ in range(3):
            self.mav.mav.param_set_send(self.target_system, self.target_component,
                                        name.encode(), float(value),
                                        mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
            echo = self.pump(wall_s / 3, lambda m: m.get_type() == "PARAM_VALUE"
                             and m.param_id == name)
            if echo is not None and math.isclose(echo.param_value, value, rel_tol=1e-6,
                                                 abs_tol=1e-6):
                return float(echo.param_value)
        raise SitlError(f"{self.label}: parameter {name} = {value} not confirmed")


def gcs_planner_command() -> list[str]:
    """The installed `gcs-planner` console script next to this interpreter, else
    `python -m api` (the same entry point)."""
    script = Path(sys.executable).with_name("gcs-planner")
    if os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, "-m", "api"]


@dataclass(frozen=True)
class UploadRun:
    returncode: int
    stdout: str
    stderr: str


def run_plan(scenario: Path, out: Path, *extra: str, timeout_s: float = 180.0) -> dict:
    """`gcs-planner plan SCENARIO --out OUT --no-plot` (the real command); its plan.json.
    Raises SitlError with the command's output when it does not exit 0."""
    try:
        done = subprocess.run([*gcs_planner_command(), "plan", str(scenario), "--out",
                               str(out), "--no-plot", *extra], capture_output=True, text=True,
                              timeout=timeout_s, cwd=ROOT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        raise SitlError(f"gcs-planner plan did not finish within {timeout_s:.0f} s") from exc
    if done.returncode != 0:
        raise SitlError(f"gcs-planner plan exited {done.returncode}:\n{done.stdout}{done.stderr}")
    return json.loads((out / "plan.json").read_text())


def run_upload(mission_dir: Path, connections: dict[str, str], *, timeout_s: float = 90.0,
               extra_args: Sequence[str] = ()) -> UploadRun:
    """`gcs-planner upload DIR --vehicle ID=CONN ...` as a subprocess (the real command)."""
    argv = [*gcs_planner_command(), "upload", str(mission_dir)]
    for uav, conn in connections.items():
        argv += ["--vehicle", f"{uav}={conn}"]
    argv += list(extra_args)
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s,
                              cwd=ROOT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        raise SitlError(f"gcs-planner upload did not finish within {timeout_s:.0f} s: "
                        f"{exc.stdout!r} {exc.stderr!r}") from exc
    return UploadRun(done.returncode, done.stdout, done.stderr)
