"""ArduPilot SITL (ArduPlane, ArduCopter) for the tests and the bench scripts.

    from tests.sitl.ardupilot import start_for_mission, fly_fleet
    with contextlib.ExitStack() as stack:
        sitls = {uav: stack.enter_context(start_for_mission("plane", out / f"{uav}.waypoints"))
                 for uav in ("uav1", "uav2", "uav3")}
        flights = fly_fleet(out, sitls)          # gcs-planner upload, arm, AUTO, measure
        spread = max(f.arrival_s for f in flights.values()) - min(...)

Each instance is started straight from the binary (what the SITL directory's start.sh
does) in its own working directory with a free instance number (`harness.claim_slot`):
SERIAL0 (TCP 5760 + 10 N) is the link the flight is watched and commanded on, SERIAL1
(TCP 5762 + 10 N) the one `gcs-planner upload` uses, so both can be open at once.
Parameters are set at boot through a defaults file (the airframe's own `.parm`, then
`BASE_PARAMS`, then the caller's), so nothing is left over from an earlier run
(the eeprom is wiped).

Times are simulated: a flight's t = 0 is the moment the takeoff starts (plane: the
switch to AUTO after arming; copter: arming in AUTO with AUTO_OPTIONS 3), an arrival
is the MISSION_ITEM_REACHED of the target item, each taken as the midpoint of the
timestamped messages around the event (GLOBAL_POSITION_INT at `position_hz`).
"""

from __future__ import annotations

import contextlib
import json
import math
import socket
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from geographiclib.geodesic import Geodesic
from pymavlink import mavutil

from mission_export.items import CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT
from mission_export.waypoints import read_waypoints
from tests.sitl.harness import (
    FlightLog,
    MavLink,
    SitlError,
    SitlProcess,
    claim_slot,
    run_plan,
    run_upload,
    sitl_dir,
)

VEHICLES = ("plane", "copter")
BINARY = {"plane": "arduplane", "copter": "arducopter"}
MODEL = {"plane": "plane", "copter": "+"}
DEFAULTS_FILE = {"plane": "plane.parm", "copter": "copter.parm"}
MODE_AUTO = {"plane": 10, "copter": 3}

_STREAM_GROUPS = ("RAW_SENS", "EXT_STAT", "RC_CHAN", "RAW_CTRL", "POSITION", "EXTRA1",
                  "EXTRA2", "EXTRA3", "PARAMS", "ADSB")
# Flying without RC or a ground station, no logs (100+ MB a flight), no periodic streams
# (the harness asks for the few messages it needs at the rates it needs).
BASE_PARAMS: dict[str, dict[str, float]] = {
    "plane": {"ARMING_SKIPCHK": -1, "FLTMODE_CH": 0, "THR_FAILSAFE": 0, "FS_GCS_ENABL": 0,
              "LOG_BITMASK": 0},
    "copter": {"ARMING_SKIPCHK": -1, "FS_THR_ENABLE": 0, "FS_GCS_ENABLE": 0,
               "LOG_BITMASK": 0, "AUTO_OPTIONS": 3},
}
for _p in BASE_PARAMS.values():
    _p.update({f"SR{k}_{g}": 0 for k in range(3) for g in _STREAM_GROUPS})


# set at the takeoff start instead of at boot (ArduPilotSitl)
FLIGHT_ONLY_PARAMS = ("SIM_WIND_SPD",)


def ports_of(n: int) -> list[tuple[int, int]]:
    """What instance N binds: TCP 5760/5762/5763 + 10 N (SERIAL0-2), UDP 5501 + 10 N (RC in)."""
    base = 5760 + 10 * n
    return [(base, socket.SOCK_STREAM), (base + 2, socket.SOCK_STREAM),
            (base + 3, socket.SOCK_STREAM), (5501 + 10 * n, socket.SOCK_DGRAM)]


@dataclass(frozen=True)
class Home:
    """SITL start: position, ground altitude AMSL and heading (a plane launches along it)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    heading_deg: float

    def arg(self) -> str:
        return f"{self.lat_deg:.8f},{self.lon_deg:.8f},{self.alt_amsl_m:.2f},{self.heading_deg:.1f}"


def home_of_mission(path: Path) -> Home:
    """Home from a `.waypoints` file: item 0's position and altitude; heading from home to
    the first item with a different position (a plane's NAV_TAKEOFF lies along its launch
    heading; a copter's is above home, so its first waypoint gives the heading)."""
    items = read_waypoints(path)
    home = items[0]
    for it in items[1:]:
        if it.command in (CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT) and (it.x, it.y) != (home.x, home.y) \
                and (it.x, it.y) != (0, 0):
            g = Geodesic.WGS84.Inverse(home.lat_deg, home.lon_deg, it.lat_deg, it.lon_deg)
            return Home(home.lat_deg, home.lon_deg, home.z, g["azi1"] % 360.0)
    return Home(home.lat_deg, home.lon_deg, home.z, 0.0)


def target_seq(path: Path) -> int:
    """The target's mission seq: the last NAV_WAYPOINT (ArduPilot numbers as the file)."""
    items = read_waypoints(path)
    return max(it.seq for it in items if it.command == CMD_NAV_WAYPOINT)


class ArduPilotSitl(SitlProcess):
    """One ArduPlane / ArduCopter SITL instance on 127.0.0.1."""

    def __init__(self, vehicle: str, home: Home, *, speedup: float = 40.0,
                 params: Mapping[str, float] | None = None, keep_dir: bool = False) -> None:
        if vehicle not in VEHICLES:
            raise ValueError(f"vehicle must be one of {VEHICLES}, got {vehicle!r}")
        where = sitl_dir()
        binary = where / BINARY[vehicle]
        slot = claim_slot(ports_of)
        self.vehicle = vehicle
        self.home = home
        self.speedup = speedup
        merged = {**BASE_PARAMS[vehicle], **(params or {})}
        # SITL's models have no ground friction against the wind: a plane standing on the
        # runway in a 5 m/s wind drifts downwind at 4.4 m/s (measured) until it arms, so
        # the wind speed is set only when the takeoff starts (`flight_params`)
        self.flight_params = {k: merged.pop(k) for k in FLIGHT_ONLY_PARAMS if k in merged}
        self.params = merged
        n = slot.number

        def argv(workdir: Path) -> list[str]:
            extra = workdir / "harness.parm"
            extra.write_text("".join(f"{k} {v:g}\n" for k, v in self.params.items()))
            return [str(binary), "--model", MODEL[vehicle], "--speedup", f"{speedup:g}",
                    "-I", str(n), "--sysid", str(n + 1), "--home", home.arg(),
                    "--defaults", f"{where / DEFAULTS_FILE[vehicle]},{extra}",
                    "--sim-address=127.0.0.1", "--serial0", "tcp:0", "-w"]

        super().__init__(argv, slot, label=f"{vehicle}-I{n}", keep_dir=keep_dir)
        self.instance = n
        self.connection = f"tcp:127.0.0.1:{5760 + 10 * n}"
        self.upload_connection = f"tcp:127.0.0.1:{5762 + 10 * n}"


def start_for_mission(vehicle: str, waypoints: Path, **kwargs: object) -> ArduPilotSitl:
    """An instance whose home (and launch heading) is the mission's."""
    return ArduPilotSitl(vehicle, home_of_mission(waypoints), **kwargs)


# MAV_SYS_STATUS / EKF_STATUS_REPORT flags the flight needs before arming.
_EKF_NEEDED = (mavutil.mavlink.EKF_ATTITUDE | mavutil.mavlink.EKF_VELOCITY_HORIZ
               | mavutil.mavlink.EKF_POS_HORIZ_ABS)
_EKF_BAD = mavutil.mavlink.EKF_CONST_POS_MODE | mavutil.mavlink.EKF_UNINITIALIZED
_M = mavutil.mavlink


@dataclass
class Flight:
    """One vehicle's flight: arrival_s is the target's MISSION_ITEM_REACHED, in simulated
    seconds since the takeoff started (None if not reached); reached_s likewise per seq."""

    uav_id: str
    vehicle: str
    target_seq: int
    log: FlightLog
    arrival_s: float | None = None
    reached_s: dict[int, float] = field(default_factory=dict)
    error: str | None = None


class _Pilot:
    """Drives one instance through the flight (in its own thread)."""

    def __init__(self, uav_id: str, sitl: ArduPilotSitl, waypoints: Path,
                 position_hz: float) -> None:
        self.uav_id = uav_id
        self.sitl = sitl
        self.target = target_seq(waypoints)
        self.position_hz = position_hz
        self.link: MavLink | None = None
        self.ready = threading.Event()
        self.go = threading.Event()
        self.abort = threading.Event()
        self.flight = Flight(uav_id, sitl.vehicle, self.target, FlightLog())
        self.label = f"{uav_id} ({sitl.label})"

    def _fail(self, step: str, detail: str) -> SitlError:
        tail = self.sitl.log_tail(5)
        texts = "; ".join(t for _, t in (self.link.log.statustext[-5:] if self.link else []))
        return SitlError(f"{self.label}: {step}: {detail}"
                         + (f" (last STATUSTEXT: {texts})" if texts else "")
                         + self._last_state()
                         + ("" if self.sitl.alive() else f" (process exited: {tail})"))

    def _last_state(self) -> str:
        """Where the vehicle was when it failed: mission item, position, speeds."""
        if self.link is None or not self.link.log.positions:
            return ""
        log = self.link.log
        p = log.positions[-1]
        seq = log.current[-1][1] if log.current else None
        t = p.t_s - log.started_s if log.started_s is not None else p.t_s
        return (f" (at t {t:.1f} s: mission item {seq}, {p.lat_deg:.6f} {p.lon_deg:.6f} "
                f"{p.alt_rel_m:.1f} m rel, horizontal {math.hypot(p.vn_mps, p.ve_mps):.1f} "
                f"m/s, down {p.vd_mps:+.1f} m/s)")

    def prepare(self, wall_s: float) -> None:
        deadline = time.monotonic() + wall_s
        if self.link is None:  # a subclass may have opened it already
            self.link = MavLink(self.sitl.connection, label=self.label)
        link = self.link
        link.wait_heartbeat(max(1.0, deadline - time.monotonic()))
        for msg_id, hz in ((_M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, self.position_hz),
                           (_M.MAVLINK_MSG_ID_VFR_HUD, 5.0),
                           (_M.MAVLINK_MSG_ID_MISSION_CURRENT, 2.0),
                           (_M.MAVLINK_MSG_ID_GPS_RAW_INT, 1.0),
                           (_M.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 1.0)):
            link.set_message_interval(msg_id, hz)
        state = {"gps": False, "ekf": False}
        if link.pump(max(0.0, deadline - time.monotonic()),
                     lambda m: self.is_ready(m, state)) is None:
            raise self._fail("prearm", f"GPS fix / EKF position not ready within {wall_s:.0f} s "
                             f"(gps {state['gps']}, ekf {state['ekf']})")
        self.ready.set()

    def is_ready(self, m: object, state: dict[str, bool]) -> bool:
        """Whether the vehicle can arm, from the messages seen so far (`state`)."""
        if m.get_type() == "GPS_RAW_INT":
            state["gps"] = m.fix_type >= 3
        elif m.get_type() == "EKF_STATUS_REPORT":
            state["ekf"] = (m.flags & _EKF_NEEDED) == _EKF_NEEDED and not m.flags & _EKF_BAD
        return state["gps"] and state["ekf"]

    def start(self) -> None:
        """The commands that start the takeoff; t = 0 is the ack of the last one."""
        if self.sitl.vehicle == "plane":  # arm, then AUTO: the takeoff starts at AUTO
            self._arm(30.0)
            self._flight_params()
            self._set_mode_auto()
        else:  # AUTO first; AUTO_OPTIONS 3: arming in AUTO takes off at once
            self._set_mode_auto()
            self._flight_params()
            self._arm(30.0)

    def _set_mode_auto(self) -> None:
        link = self.link
        result = link.command(_M.MAV_CMD_DO_SET_MODE,
                              (_M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_AUTO[self.sitl.vehicle]))
        if result != _M.MAV_RESULT_ACCEPTED:
            raise self._fail("mode AUTO", f"refused (MAV_RESULT {result})")

    def _arm(self, wall_s: float) -> None:
        link = self.link
        deadline = time.monotonic() + wall_s
        result = None
        while time.monotonic() < deadline:  # the EKF may need a few more seconds: retry
            result = link.command(_M.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
            if result == _M.MAV_RESULT_ACCEPTED:
                return
            link.pump(1.0)
        raise self._fail("arm", f"refused (MAV_RESULT {result}) for {wall_s:.0f} s")

    def _flight_params(self) -> None:
        for name, value in self.sitl.flight_params.items():
            self.link.set_param(name, value)

    def fly(self, sim_timeout_s: float, wall_deadline: float) -> None:
        link = self.link
        self.start()
        start = link.wait_sim_time()
        link.pump(2.0, lambda m: link.sim_time_s is not None and link.sim_time_s > start)
        # the command's ack came between the last two timestamped messages
        link.log.started_s = 0.5 * (start + (link.sim_time_s or start))
        stop_sim = link.log.started_s + sim_timeout_s
        while self.target not in link.log.reached_s:
            if self.abort.is_set():
                raise self._fail("flight", "aborted (another vehicle failed)")
            if time.monotonic() > wall_deadline:
                raise self._fail("flight", f"target item {self.target} not reached before the "
                                 f"wall-clock timeout (simulated "
                                 f"{link.log.since_start(link.sim_time_s or 0):.0f} s flown)")
            if (link.sim_time_s or 0.0) > stop_sim:
                raise self._fail("flight", f"target item {self.target} not reached within "
                                 f"{sim_timeout_s:.0f} s simulated")
            if not self.sitl.alive():
                raise self._fail("flight", "SITL process died")
            link.pump(0.5)
        # one more timestamped message settles the midpoint of the last event
        link.pump(1.0, lambda m: getattr(m, "time_boot_ms", None) is not None)
        f = self.flight
        f.log = link.log
        f.reached_s = {seq: link.log.since_start(t) for seq, t in link.log.reached_s.items()}
        f.arrival_s = f.reached_s.get(self.target)


def fly_fleet(mission_dir: Path, sitls: Mapping[str, ArduPilotSitl], *,
              sim_timeout_s: float = 900.0, wall_timeout_s: float = 240.0,
              position_hz: float = 20.0, upload_args: tuple[str, ...] = ()) -> dict[str, Flight]:
    """Upload `mission_dir/<uav>.waypoints` to each instance with `gcs-planner upload`,
    arm, AUTO, and watch every vehicle until it reaches its target item.

    Raises SitlError naming the vehicle and step when anything fails or a bound
    (`sim_timeout_s` of simulated flight, `wall_timeout_s` for everything) is exceeded;
    the instances are left running (their owner stops them).
    """
    deadline = time.monotonic() + wall_timeout_s
    # each instance's own pilot class (PX4: tests.sitl.px4.Px4Pilot), so fleets can mix
    pilots = {uav: getattr(s, "pilot_class", _Pilot)(uav, s, mission_dir / f"{uav}.waypoints",
                                                     position_hz)
              for uav, s in sitls.items()}
    errors: dict[str, BaseException] = {}

    def run(p: _Pilot) -> None:
        try:
            p.prepare(min(90.0, deadline - time.monotonic()))
            while not p.go.wait(0.2):  # keep the link read while the upload runs
                if p.abort.is_set():
                    return
                p.link.pump(0.2)
            p.fly(sim_timeout_s, deadline)
        except BaseException as exc:  # reported by the caller's thread
            errors[p.uav_id] = exc
            for other in pilots.values():
                other.abort.set()

    threads = [threading.Thread(target=run, args=(p,), name=f"sitl-{u}", daemon=True)
               for u, p in pilots.items()]
    try:
        for t in threads:
            t.start()
        up = run_upload(mission_dir, {u: s.upload_connection for u, s in sitls.items()},
                        timeout_s=max(10.0, min(120.0, deadline - time.monotonic())),
                        extra_args=upload_args)
        if up.returncode != 0:
            raise SitlError(f"gcs-planner upload exited {up.returncode}:\n{up.stdout}{up.stderr}")
        for p in pilots.values():
            p.go.set()
        for t in threads:
            t.join(max(0.0, deadline - time.monotonic()) + 5.0)
    finally:
        for p in pilots.values():
            p.abort.set()
            p.go.set()
        for t in threads:
            t.join(10.0)
        for p in pilots.values():
            if p.link is not None:
                p.link.close()
    if errors:
        first = next(iter(errors.values()))
        detail = "; ".join(str(e) for e in errors.values())
        raise SitlError(detail) from first
    for p in pilots.values():
        if p.flight.arrival_s is None:
            raise SitlError(f"{p.label}: no arrival recorded")
    return {u: p.flight for u, p in pilots.items()}


@contextlib.contextmanager
def fleet_for_missions(vehicle: str, mission_dir: Path, uav_ids: list[str],
                       **kwargs: object) -> object:
    """One instance per UAV with its mission's home; all stopped on exit."""
    with contextlib.ExitStack() as stack:
        yield {u: stack.enter_context(start_for_mission(vehicle, mission_dir / f"{u}.waypoints",
                                                        **kwargs)) for u in uav_ids}


def arrival_spread_s(flights: Mapping[str, Flight]) -> float:
    arrivals = [f.arrival_s for f in flights.values()]
    return max(arrivals) - min(arrivals)


def wind_params(scenario: Mapping) -> dict[str, float]:
    """SITL parameters for the scenario's wind: the same constant wind at every height
    (SIM_WIND_T 1, "no limit"; the default scales it down below SIM_WIND_T_ALT), no
    turbulence. {} in calm air."""
    w = scenario.get("wind")
    if not w or not w["speed_mps"]:
        return {}
    return {"SIM_WIND_SPD": float(w["speed_mps"]), "SIM_WIND_DIR": float(w["from_deg"]),
            "SIM_WIND_T": 1.0, "SIM_WIND_TURB": 0.0}


@dataclass
class FleetFlight:
    """A planned scenario flown: plan.json, each vehicle's flight, T* and the spread."""

    plan: dict
    flights: dict[str, Flight]
    t_star_s: float
    spread_s: float

    def offsets_s(self) -> dict[str, float]:
        """Each arrival minus the planned T* (simulated s)."""
        return {u: f.arrival_s - self.t_star_s for u, f in self.flights.items()}


def fly_scenario(scenario: Mapping, out: Path, *, speedup: float = 40.0,
                 wall_timeout_s: float = 240.0) -> FleetFlight:
    """Plan `scenario` with `gcs-planner plan` into `out`, fly every UAV on its own SITL
    instance (its vehicle type, the scenario's wind as SIM_WIND_*), measure."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenario.json"
    path.write_text(json.dumps(scenario))
    plan = run_plan(path, out / "plan")
    vehicle = "copter" if scenario.get("mission", {}).get("vehicle_type") == "multirotor" \
        else "plane"
    ids = [u["id"] for u in scenario["fleet"]]
    with fleet_for_missions(vehicle, out / "plan", ids, speedup=speedup,
                            params=wind_params(scenario)) as sitls:
        flights = fly_fleet(out / "plan", sitls, wall_timeout_s=wall_timeout_s)
    return FleetFlight(plan, flights, float(plan["missions"]["arrival_time_s"]),
                       arrival_spread_s(flights))


