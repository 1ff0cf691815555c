"""Speed preflight: read the autopilot's speed limits and refuse (or widen them for)
DO_CHANGE_SPEED commands outside them, before any item is sent."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mission_export.items import (
    CMD_DO_CHANGE_SPEED,
    SPEED_TYPE_AIRSPEED,
    SPEED_TYPE_GROUNDSPEED,
    MissionItemInt,
)
from mission_export.mavlink_link import MavlinkLink, VehicleIdentity
from mission_export.upload.errors import SpeedLimitError
from mission_export.upload.options import UploadOptions
from mission_export.vehicle_params import ParamValue, read_param, set_param

# MAV_TYPE values by number: pymavlink versions name the VTOL entries differently.
PLANE_TYPES = frozenset({
    1,  # FIXED_WING
    19, 20, 21, 22, 23, 24, 25,  # VTOL duo/quad/tilt rotor, fixed rotor, tailsitter, tiltwing
})
COPTER_TYPES = frozenset({
    2, 3, 4, 13, 14, 15,  # QUADROTOR, COAXIAL, HELICOPTER, HEXAROTOR, OCTOROTOR, TRICOPTER
    29, 35, 43,  # DODECAROTOR, DECAROTOR, GENERIC_MULTIROTOR
})



def speed_commands(items: Sequence[MissionItemInt]) -> list[tuple[int, int, float]]:
    """(seq, speed type, speed m/s) of every DO_CHANGE_SPEED that sets a speed
    (param2 > 0; -1 means "no change")."""
    return [(item.seq, int(item.param1), item.param2) for item in items
            if item.command == CMD_DO_CHANGE_SPEED and item.param2 > 0]



@dataclass(frozen=True)
class SpeedLimitRule:
    """Parameters bounding DO_CHANGE_SPEED on one kind of vehicle.

    candidates: (min name | None, max name) pairs, tried in order (renamed
    parameters across firmware versions); scale: parameter unit -> m/s, unless
    `scales` names another for a parameter (a rename that also changed the unit);
    speed_types: the DO_CHANGE_SPEED types checked; enforced: False when the
    autopilot flies the command anyway and the check only warns.
    """

    label: str
    candidates: tuple[tuple[str | None, str], ...]
    scale: float = 1.0
    scales: tuple[tuple[str, float], ...] = ()
    speed_types: frozenset[int] = frozenset({SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED})
    enforced: bool = True

    def scale_of(self, name: str) -> float:
        return dict(self.scales).get(name, self.scale)


# ArduPlane ignores DO_CHANGE_SPEED airspeeds outside AIRSPEED_MIN..AIRSPEED_MAX
# (ARSPD_FBW_MIN/MAX before 4.5). A ground speed is checked against the same
# limits: in still air it is the airspeed the aircraft must fly.
ARDUPLANE_RULE = SpeedLimitRule("ArduPlane", (("AIRSPEED_MIN", "AIRSPEED_MAX"),
                                              ("ARSPD_FBW_MIN", "ARSPD_FBW_MAX")))
# ArduCopter: DO_CHANGE_SPEED overrides WP_SPD (m/s; WPNAV_SPEED in cm/s before 4.7),
# which is only the default; it is read to warn about speeds above it, never to refuse.
ARDUCOPTER_RULE = SpeedLimitRule("ArduCopter", ((None, "WP_SPD"), (None, "WPNAV_SPEED")),
                                 scale=1.0, scales=(("WPNAV_SPEED", 0.01),), enforced=False)
PX4_FIXED_WING_RULE = SpeedLimitRule("PX4 fixed-wing", (("FW_AIRSPD_MIN", "FW_AIRSPD_MAX"),))
PX4_MULTICOPTER_RULE = SpeedLimitRule("PX4 multicopter", ((None, "MPC_XY_VEL_MAX"),))


def speed_limit_rule(identity: VehicleIdentity) -> SpeedLimitRule | None:
    """The rule for this autopilot and airframe, or None when none is known."""
    if identity.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA:
        if identity.mav_type in PLANE_TYPES:
            return ARDUPLANE_RULE
        if identity.mav_type in COPTER_TYPES:
            return ARDUCOPTER_RULE
    if identity.autopilot == mavlink2.MAV_AUTOPILOT_PX4:
        if identity.mav_type in PLANE_TYPES:
            return PX4_FIXED_WING_RULE
        if identity.mav_type in COPTER_TYPES:
            return PX4_MULTICOPTER_RULE
    return None


def check_speed_limits(link: MavlinkLink, vehicle: str, options: UploadOptions,
                       mission: Sequence[MissionItemInt], warnings: list[str]) -> None:
    """Refuse (SpeedLimitError) or, with `options.set_speed_limits`, widen the
    autopilot's limits for every DO_CHANGE_SPEED; append to `warnings` what is
    not checked. `link` has seen the vehicle's heartbeat."""
    identity = link.identity
    assert identity is not None  # the session opens on a heartbeat
    speeds = speed_commands(mission)
    if not speeds:
        return
    listed = ", ".join(f"{speed:g} m/s (seq {seq})" for seq, _type, speed in speeds)
    rule = speed_limit_rule(identity)
    if rule is None:
        warnings.append(
            f"speed limits not checked: no known speed parameters for autopilot "
            f"{identity.autopilot_name} (vehicle type {identity.type_name}); "
            f"DO_CHANGE_SPEED {listed}")
        return
    checked = [(seq, speed) for seq, kind, speed in speeds if kind in rule.speed_types]
    unchecked = [(seq, kind, speed) for seq, kind, speed in speeds
                 if kind not in rule.speed_types]
    for seq, kind, speed in unchecked:
        warnings.append(f"speed limits not checked for DO_CHANGE_SPEED type {kind} "
                        f"{speed:g} m/s (seq {seq}) on {rule.label}")
    if not checked:
        return
    limits = _read_limits(link, options, rule, warnings)
    if limits is None:
        names = " or ".join("/".join(n for n in pair if n) for pair in rule.candidates)
        warnings.append(f"speed limits not checked: {names} did not answer within "
                        f"{options.param_timeout_s:g} s "
                        f"({options.param_retries + 1} requests); "
                        f"DO_CHANGE_SPEED {listed}")
        return
    low, high = limits
    min_mps = low.value * rule.scale_of(low.name) if low else None
    max_mps = high.value * rule.scale_of(high.name)
    outside = tuple(speed for _seq, speed in checked if speed > max_mps + 1e-6
                    or (min_mps is not None and speed < min_mps - 1e-6))
    if not outside:
        return
    bounds = (f"{low.name}..{high.name} = {min_mps:g}..{max_mps:g} m/s" if low
              else f"{high.name} = {max_mps:g} m/s")
    offending = ", ".join(f"{speed:g} m/s (seq {seq})" for seq, speed in checked
                          if speed in outside)
    if not rule.enforced:
        warnings.append(f"DO_CHANGE_SPEED {offending} above {bounds}: {rule.label} "
                        "flies it anyway (the mission overrides the default)")
        return
    if not options.set_speed_limits:
        raise SpeedLimitError(
            vehicle,
            f"DO_CHANGE_SPEED {offending} outside {bounds}; {rule.label} would not fly "
            "these speeds. Plan within the limits or pass --set-speed-limits "
            "(UploadOptions.set_speed_limits) to widen them",
            speeds_mps=outside, min_mps=min_mps, max_mps=max_mps,
            min_param=low.name if low else None, max_param=high.name)
    _widen_limits(link, vehicle, options, rule, low, high,
                  [speed for _seq, speed in checked], warnings)


def _read_limits(link: MavlinkLink, options: UploadOptions, rule: SpeedLimitRule,
                 warnings: list[str]) -> tuple[ParamValue | None, ParamValue] | None:
    """The first candidate (min, max) pair whose max answers; None when none does."""
    for min_name, max_name in rule.candidates:
        high = read_param(link, max_name, timeout_s=options.param_timeout_s,
                          retries=options.param_retries)
        if high is None:
            continue
        low = None
        if min_name is not None:
            low = read_param(link, min_name, timeout_s=options.param_timeout_s,
                             retries=options.param_retries)
            if low is None:
                warnings.append(f"{min_name} did not answer: minimum speed not checked")
        return low, high
    return None


def _widen_limits(link: MavlinkLink, vehicle: str, options: UploadOptions,
                  rule: SpeedLimitRule, low: ParamValue | None, high: ParamValue,
                  speeds: Sequence[float], warnings: list[str]) -> None:
    """PARAM_SET the limits outwards to contain `speeds`, each confirmed."""
    wanted: list[tuple[ParamValue, float, bool]] = []  # (param, new value in m/s, is max)
    if max(speeds) > high.value * rule.scale_of(high.name):
        wanted.append((high, max(speeds), True))
    if low is not None and min(speeds) < low.value * rule.scale_of(low.name):
        wanted.append((low, min(speeds), False))
    for param, speed_mps, is_max in wanted:
        value = speed_mps / rule.scale_of(param.name)
        if param.is_integer:  # round outwards so the limit still contains the speed
            value = float(math.ceil(value - 1e-9) if is_max else math.floor(value + 1e-9))
        confirmed = set_param(link, param.name, value, param.param_type,
                              timeout_s=options.param_timeout_s,
                              retries=options.param_retries)
        ok = confirmed is not None and (
            confirmed.value >= value - 1e-3 if is_max else confirmed.value <= value + 1e-3)
        if not ok:
            answer = "no PARAM_VALUE" if confirmed is None else f"{confirmed.value:g}"
            raise SpeedLimitError(
                vehicle,
                f"PARAM_SET {param.name} = {value:g} not confirmed (vehicle answered {answer})",
                speeds_mps=tuple(speeds),
                min_mps=low.value * rule.scale_of(low.name) if low else None,
                max_mps=high.value * rule.scale_of(high.name), min_param=low.name if low else None,
                max_param=high.name, code="PARAM_SET_FAILED")
        warnings.append(f"set {param.name} {param.value:g} -> {confirmed.value:g} "
                        f"for DO_CHANGE_SPEED {speed_mps:g} m/s")
