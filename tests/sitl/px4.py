"""PX4 SITL (PX4's built-in SIH simulator, headless) for the tests and the bench scripts,
shaped like `tests/sitl/ardupilot.py` so that one `fly_fleet` flies both, mixed.

    from tests.sitl.px4 import px4_for_mission
    from tests.sitl.ardupilot import fly_fleet
    with px4_for_mission("plane", out / "uav1.waypoints", speed_factor=4) as sitl:
        flights = fly_fleet(out, {"uav1": sitl})

What the SITL directory's `px4-start.sh` does, done here with a free instance number
(`harness.claim_slot`): instance N is MAVLink system N + 1; its onboard link sends from
UDP 14580 + N to 127.0.0.1:14540 + N (watched with `udpin`), its ground-station link
listens on UDP 18570 + N and answers whoever speaks first (`gcs-planner upload` uses it
with `udpout`, so both can be open at once). It runs in a fresh working directory with
its parameters at boot from `PX4_PARAM_<NAME>` (PX4's rcS reads them), home from
`PX4_HOME_LAT/LON/ALT`, the simulation speed from `PX4_SIM_SPEED_FACTOR`.

The PX4 build is one multi-call binary: the startup script runs `px4-param`,
`px4-commander`, ... which must be symlinks to `px4`. A copy of the build where those
links became plain files (3 bytes, "px4", not executable: the script then fails with
"px4-param: Permission denied" and no vehicle comes up) is run through a directory of
fresh links beside the instance instead; the build itself is never touched.

Times are simulated (PX4 SIH stamps `time_boot_ms` with lockstep time). A flight's t = 0
is the ack of the arming, given in mode AUTO.MISSION: PX4 starts the mission (the
takeoff) on arming.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import time
from collections.abc import Iterable, Mapping
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from mission_export.items import CMD_NAV_WAYPOINT
from mission_export.waypoints import read_waypoints
from tests.sitl.ardupilot import _M, Home, _Pilot, home_of_mission
from tests.sitl.harness import SitlError, SitlProcess, claim_slot, instance_range, sitl_dir

VEHICLES = ("plane", "copter")
AIRFRAME = {"plane": ("airplane", 10041), "copter": ("quadx", 10040)}
ONBOARD_PORT = 14540  # the onboard link sends to 14540 + N
# PX4's own startup script sends the onboard link of every instance above 9 to 14549
# (one port for all); instances 20-39 run with a copy of its MAVLink script that keeps
# 14540 + N (14560-14579: clear of 14550, where the ground-station links send, and of
# the onboard links' own 14580 + N). 10-19 are not used.
STOCK_INSTANCES = range(0, 10)
PATCHED_INSTANCES = range(20, 40)
MAVLINK_SCRIPT = Path("init.d-posix") / "px4-rc.mavlink"
SHARED_REMOTE_LINE = "[ \"$px4_instance\" -gt 9 ] && udp_offboard_port_remote=14549"
GCS_PORT = 18570  # the ground-station link listens on 18570 + N
# The onboard link's streams the flight does not need (measured: ATTITUDE 71/s,
# HIGHRES_IMU 50/s, ... of 335 messages a simulated second)
QUIET_STREAMS = ("ATTITUDE", "HIGHRES_IMU", "ATTITUDE_QUATERNION", "ODOMETRY",
                 "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW", "POSITION_TARGET_LOCAL_NED",
                 "DISTANCE_SENSOR", "ATTITUDE_TARGET", "ALTITUDE", "TIMESYNC")
PX4_MAIN_MODE_AUTO = 4
PX4_SUB_MODE_AUTO_MISSION = 4

# No logger (~60 MB of log a 4-minute flight, and CPU).
BASE_PARAMS: dict[str, float] = {"SDLOG_BACKEND": 0}
# px4-start.sh's default for planes: a fixed-wing mission without a landing is refused at
# start unless MIS_TKO_LAND_REQ is 0 (the mission builder and the upload check it).
# The SIH airplane takes off "launched" (RWTO_TKOFF 0, no launch detection: full throttle
# from the arming): with the airframe's runway takeoff it stalls when the takeoff hands
# over to the mission on this SIH build; launched, it flies the mission
# (docs/calibration.md "PX4 fixed wing").
PLANE_PARAMS: dict[str, float] = {"MIS_TKO_LAND_REQ": 0, "RWTO_TKOFF": 0,
                                  "FW_LAUN_DETCN_ON": 0}


def binary_missing() -> str | None:
    """None when the PX4 build is in the SITL directory, else the reason to skip."""
    binary = sitl_dir() / "px4" / "bin" / "px4"
    if os.access(binary, os.X_OK) and (sitl_dir() / "px4" / "etc").is_dir():
        return None
    return (f"PX4 SITL build not found at {binary} (set GCS_PLANNER_SITL_DIR to the "
            "directory holding px4/)")


def ports_of(n: int) -> list[tuple[int, int]]:
    """What instance N binds (UDP): its MAVLink links' local ports, and 14540 + N where
    the harness listens for its onboard link."""
    return [(p + n, socket.SOCK_DGRAM)
            for p in (GCS_PORT, 14580, 14280, 13030, 19450, ONBOARD_PORT)]


def _links_work(bin_dir: Path) -> bool:
    probe = bin_dir / "px4-param"
    return probe.exists() and os.access(probe, os.X_OK)


def command_dir(px4_dir: Path, workdir: Path) -> Path:
    """The directory of `px4` and its `px4-*` commands: the build's own when its links
    work, else fresh links in `workdir/bin` (module docstring)."""
    bin_dir = px4_dir / "bin"
    if _links_work(bin_dir):
        return bin_dir
    links = workdir / "bin"
    links.mkdir(exist_ok=True)
    for entry in bin_dir.iterdir():
        link = links / entry.name
        if entry.name == "px4":
            link.symlink_to(entry.resolve())
        elif entry.name.startswith("px4-") and entry.suffix != ".sh":
            link.symlink_to("px4")
        else:  # px4-alias.sh
            shutil.copy(entry, link)
    return links


def usable_instance(n: int) -> bool:
    return n in STOCK_INSTANCES or n in PATCHED_INSTANCES


def etc_dir(px4_dir: Path, workdir: Path, n: int) -> Path:
    """The startup files for instance N: the build's own for 0-9, else a copy in
    `workdir/px4-etc` whose onboard link sends to 14540 + N (the build is never touched)."""
    etc = px4_dir / "etc"
    if n in STOCK_INSTANCES:
        return etc
    copy = workdir / "px4-etc"
    shutil.copytree(etc, copy, symlinks=True)
    script = copy / MAVLINK_SCRIPT
    text = script.read_text()
    if SHARED_REMOTE_LINE not in text:
        raise SitlError(f"{etc / MAVLINK_SCRIPT}: no line {SHARED_REMOTE_LINE!r} to drop; "
                        f"run PX4 instances {STOCK_INSTANCES.start}-{STOCK_INSTANCES.stop - 1}")
    script.write_text(text.replace(SHARED_REMOTE_LINE, ": # onboard link: 14540 + N"))
    return copy


class Px4Sitl(SitlProcess):
    """One PX4 SIH instance on 127.0.0.1 (vehicle "plane" or "copter")."""

    autopilot = "px4"

    def __init__(self, vehicle: str, home: Home, *, speed_factor: float = 4.0,
                 params: Mapping[str, float] | None = None, keep_dir: bool = False) -> None:
        if vehicle not in VEHICLES:
            raise ValueError(f"vehicle must be one of {VEHICLES}, got {vehicle!r}")
        px4_dir = sitl_dir() / "px4"
        model, airframe = AIRFRAME[vehicle]
        candidates = [n for n in instance_range() if usable_instance(n)]
        if not candidates:
            raise SitlError(f"no PX4 instance number in {instance_range()}: PX4 instances "
                            f"are {STOCK_INSTANCES.start}-{STOCK_INSTANCES.stop - 1} or "
                            f"{PATCHED_INSTANCES.start}-{PATCHED_INSTANCES.stop - 1}")
        slot = claim_slot(ports_of, candidates)
        n = slot.number
        self.vehicle = vehicle
        self.home = home
        self.speedup = speed_factor
        self.params = {**BASE_PARAMS, **(PLANE_PARAMS if vehicle == "plane" else {}),
                       **(params or {})}
        self._env: dict[str, str] = {
            "PX4_SYS_AUTOSTART": str(airframe), "PX4_SIMULATOR": "sihsim",
            "PX4_SIM_MODEL": f"sihsim_{model}", "PX4_SIM_SPEED_FACTOR": f"{speed_factor:g}",
            "PX4_HOME_LAT": f"{home.lat_deg:.8f}", "PX4_HOME_LON": f"{home.lon_deg:.8f}",
            "PX4_HOME_ALT": f"{home.alt_amsl_m:.2f}",
            **{f"PX4_PARAM_{k}": f"{v:g}" for k, v in self.params.items()},
        }

        def argv(workdir: Path) -> list[str]:
            commands = command_dir(px4_dir, workdir)
            self._env["PATH"] = f"{commands}{os.pathsep}{os.environ.get('PATH', '')}"
            return [str(commands / "px4"), "-i", str(n), "-d", str(etc_dir(px4_dir, workdir, n))]

        super().__init__(argv, slot, label=f"px4-{vehicle}-I{n}", env=self._env,
                         keep_dir=keep_dir)
        self.instance = n
        self.system_id = n + 1
        self.connection = f"udpin:127.0.0.1:{ONBOARD_PORT + n}"
        self.upload_connection = f"udpout:127.0.0.1:{GCS_PORT + n}"


STARTED_TEXT = "Startup script returned successfully"
FAILED_TEXT = "Startup script returned with return value"


def wait_started(sitls: Iterable[Px4Sitl], wall_s: float = 60.0) -> None:
    """Until every instance's log says its startup script finished (its MAVLink links,
    mission store and navigator run); SitlError with the log's tail otherwise."""
    deadline = time.monotonic() + wall_s
    pending = list(sitls)
    while pending:
        for sitl in list(pending):
            text = sitl.log_path.read_text(errors="replace") if sitl.log_path.exists() else ""
            if STARTED_TEXT in text:
                pending.remove(sitl)
            elif FAILED_TEXT in text or not sitl.alive():
                raise SitlError(f"{sitl.label}: PX4 did not start:\n{sitl.log_tail()}")
        if pending and time.monotonic() > deadline:
            raise SitlError(f"{', '.join(s.label for s in pending)}: PX4 not started within "
                            f"{wall_s:.0f} s:\n{pending[0].log_tail()}")
        time.sleep(0.1)


def px4_for_mission(vehicle: str, waypoints: Path, **kwargs: object) -> Px4Sitl:
    """An instance whose home is the mission's (PX4 SIH starts facing north)."""
    return Px4Sitl(vehicle, home_of_mission(waypoints), **kwargs)


@contextlib.contextmanager
def px4_fleet_for_missions(vehicle: str, mission_dir: Path, uav_ids: list[str],
                           **kwargs: object) -> object:
    """One PX4 instance per UAV with its mission's home; all stopped on exit."""
    with contextlib.ExitStack() as stack:
        sitls = {u: stack.enter_context(px4_for_mission(vehicle, mission_dir / f"{u}.waypoints",
                                                        **kwargs)) for u in uav_ids}
        wait_started(sitls.values())
        yield sitls


class Px4Pilot(_Pilot):
    """`ardupilot._Pilot` with PX4's conventions: the mission has no home item (the
    target's seq is one less than in the file), readiness is a 3-D fix and a global
    position, and the flight starts by arming in AUTO.MISSION."""

    def __init__(self, uav_id: str, sitl: Px4Sitl, waypoints: Path,
                 position_hz: float) -> None:
        super().__init__(uav_id, sitl, waypoints, position_hz)
        items = read_waypoints(waypoints)
        self.target = max(it.seq for it in items if it.command == CMD_NAV_WAYPOINT) - 1
        self.flight.target_seq = self.target

    def prepare(self, wall_s: float) -> None:
        """As ArduPilot's, after turning off the onboard link's high-rate streams
        (~350 messages a simulated second, 4x that at speed factor 4: parsing them for a
        fleet starves a loaded machine, and the upload's replies come late)."""
        from tests.sitl.ardupilot import MavLink

        self.link = MavLink(self.sitl.connection, label=self.label)
        self.link.wait_heartbeat(min(wall_s, 30.0))
        link = self.link
        for _ in range(2):  # best effort, no ack awaited (a lost one costs only CPU)
            for name in QUIET_STREAMS:
                link.mav.mav.command_long_send(
                    link.target_system, link.target_component,
                    _M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                    getattr(mavlink2, f"MAVLINK_MSG_ID_{name}"), -1, 0, 0, 0, 0, 0)
            link.pump(0.2)
        super().prepare(wall_s)

    def is_ready(self, m: object, state: dict[str, bool]) -> bool:
        if m.get_type() == "GPS_RAW_INT":
            state["gps"] = m.fix_type >= 3
        elif m.get_type() == "GLOBAL_POSITION_INT":
            state["ekf"] = True
        return state["gps"] and state["ekf"]

    def start(self) -> None:
        result = self.link.command(_M.MAV_CMD_DO_SET_MODE, (
            _M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_AUTO,
            PX4_SUB_MODE_AUTO_MISSION))
        if result != _M.MAV_RESULT_ACCEPTED:
            raise self._fail("mode AUTO.MISSION", f"refused (MAV_RESULT {result})")
        self._arm(30.0)


Px4Sitl.pilot_class = Px4Pilot
