"""Vehicle profiles: what the timing model and the mission builder need to know of a type.

The default profiles are ArduPlane and ArduCopter SITL (4.8-dev, default airframes),
measured with bench/calibrate_ardupilot.py (data, method and residuals in
docs/calibration.md): a plane's NAV_TAKEOFF runs at full throttle whatever the commanded
speed; DO_CHANGE_SPEED holds an equivalent airspeed, and the true airspeed follows the ISA
density ratio (on these binaries squared: their simulated pitot converts twice); a
copter's takeoff, start, stop and corners are measured.

A profile is a value: a user with another airframe builds another profile (e.g. from a
SITL or flight log of their own, with the calibration script) and passes it to
`build_missions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from gcs_planner.atmosphere import eas_to_tas

# What the speed command holds: the (equivalent) airspeed, as a plane does, or the
# ground speed, as a multirotor does (mission_export.items maps it to DO_CHANGE_SPEED's
# speed type).
SpeedType = Literal["airspeed", "ground_speed"]


@dataclass(frozen=True)
class TakeoffSample:
    """One measured takeoff: climb to `alt_m` above home took `time_s` over
    `distance_m` of ground from the launch point."""

    alt_m: float
    time_s: float
    distance_m: float


@dataclass(frozen=True)
class VehicleProfile:
    """Per vehicle type: takeoff, speed command and arrival behaviour.

    vehicle_type: "fixed_wing" (climbs out along its heading) or "multirotor" (vertical).
    speed_type: what the speed command holds, "airspeed" or "ground_speed".
    takeoff_pitch_deg: NAV_TAKEOFF param1 (planes only; None for multirotors).
    takeoff_table: measured takeoffs, by increasing altitude; interpolated linearly and
        extrapolated beyond the last sample with the last slope. For a vertical takeoff
        (multirotor) the table is empty and `climb_rate_mps` is used instead.
    takeoff_alt_range_m: the takeoff altitude above home is clipped to this range.
    climb_rate_mps: vertical takeoff climb rate (multirotor).
    acceleration_mps2: horizontal acceleration; None means the speed change is
        absorbed in the takeoff table (fixed wing at full throttle).
    speed_limits_mps: commanded speeds the autopilot accepts (AIRSPEED_MIN/MAX or
        WPNAV_SPEED range); a command outside is refused with the numbers.
    acceptance_radius_m: target acceptance radius (NAV_WAYPOINT param2) when the
        scenario does not set one.
    acceptance_time_s: if set (and the scenario sets no radius), each UAV's radius is
        the distance it flies in this time at its own final ground speed, so the fleet
        reaches the radius and passes the target point in step (None: fixed radius).
    loiter_radius_m: NAV_LOITER_TIME / NAV_LOITER_UNLIM radius (param3); 0 = default.
    tas_exponent, airspeed_scale: true airspeed / commanded speed =
        airspeed_scale * (ISA TAS/EAS at the altitude) ** tas_exponent (`tas_ratio_at`).
        Physics for an aircraft whose pitot measures EAS: exponent 1, scale 1. Exponent 0
        and scale 1 for ground-speed control (multirotor).
    climb_out_speed_mps, speed_settle_s: a plane leaves its full-throttle climb at this
        speed (in command units: equivalent airspeed) and settles on the command with
        this time constant (0: no term).
    takeoff_delay_s: a vertical takeoff's time before the climb at `climb_rate_mps`
        counts (spool-up, the "takeoff complete" check).
    start_stop_s: a multirotor's start from the hover and stop at the target cost this
        plus v / acceleration_mps2 against flying at constant speed.
    corner_s_per_rad_mps, corner_free_speed_mps, corner_free_rad: a multirotor slows down
        at each corner, losing corner_s_per_rad_mps * (theta - corner_free_rad) *
        (v - corner_free_speed_mps) seconds (theta the heading change in radians; nothing
        below that speed, nothing for a corner of at most corner_free_rad: its S-curve
        blends it at speed).
    horizontal_speed: the command is the horizontal ground speed (ArduCopter's
        WPNAV_SPEED: a climbing or descending leg takes its horizontal length / v), unless
        the leg's vertical speed would then exceed climb_rate_mps up or descent_rate_mps
        down, when it takes its height change / that rate. False: the speed along the
        3-D leg.
    corner_cap_accel_mps2, corner_cap_s_per_mps: PX4's multicopter trajectory slows to
        a corner speed cap at each waypoint, sqrt(corner_cap_accel_mps2 * radius *
        cot(theta / 2)) (`px4_corner_speed_mps`: MPC_XY_TRAJ_P * MPC_ACC_HOR, radius the
        waypoint's acceptance radius, theta the heading change), and loses
        corner_cap_s_per_mps * (v - cap) seconds there when v is above the cap (0: no term).
    waypoint_acceptance_m: the acceptance radius written into the intermediate
        waypoints (NAV_WAYPOINT param2); None: 0, the autopilot's own default.
    top_speed_mps: the fastest it really flies (through the air), below what it accepts as
        a command (`speed_limits_mps`); None: the command limit. The export plans no
        window beyond it.
    residual_s: arrival-time uncertainty left after this model (measured spread of a
        modelled SITL flight for fixed wing; an estimate for multirotor).
    vertical_limit_residual_s: for a horizontal-speed profile, the uncertainty of a
        mission with a leg at its vertical speed limit (the vertical accelerations are
        not modelled); None: residual_s always.
    bank_limit_deg: the bank of its tightest turn (ArduPlane ROLL_LIMIT_DEG), giving
        the minimum turn radius v^2 / (g tan(bank)) (gcs_planner.turns); None: it
        may stop and turn (multirotor). A scenario's limits.max_bank_deg overrides it.
    autopilot: whose conventions the mission follows, "ardupilot" or "px4" (PX4: no
        terrain frame, the takeoff pitch is the autopilot's FW_TKO_PITCH_MIN).
    """

    vehicle_type: Literal["fixed_wing", "multirotor", "point_mass"]
    speed_type: SpeedType
    takeoff_pitch_deg: float | None
    takeoff_table: tuple[TakeoffSample, ...]
    takeoff_alt_range_m: tuple[float, float]
    climb_rate_mps: float
    acceleration_mps2: float | None
    speed_limits_mps: tuple[float, float]
    acceptance_radius_m: float
    acceptance_time_s: float | None
    loiter_radius_m: float
    tas_exponent: float
    airspeed_scale: float
    residual_s: float
    climb_out_speed_mps: float = 0.0
    speed_settle_s: float = 0.0
    takeoff_delay_s: float = 0.0
    start_stop_s: float = 0.0
    corner_s_per_rad_mps: float = 0.0
    corner_free_speed_mps: float = 0.0
    corner_free_rad: float = 0.0
    horizontal_speed: bool = False
    vertical_limit_residual_s: float | None = None
    descent_rate_mps: float | None = None
    corner_cap_accel_mps2: float = 0.0
    corner_cap_s_per_mps: float = 0.0
    waypoint_acceptance_m: float | None = None
    top_speed_mps: float | None = None
    bank_limit_deg: float | None = None
    autopilot: Literal["ardupilot", "px4"] = "ardupilot"

    def waypoint_radius_m(self) -> float:
        """The acceptance radius at the route's intermediate waypoints."""
        return self.acceptance_radius_m if self.waypoint_acceptance_m is None \
            else self.waypoint_acceptance_m

    def min_turn_radius_m(self, speed_mps: np.ndarray | float) -> np.ndarray:
        """The tightest turn (m) at true airspeeds speed_mps (0: stops and turns)."""
        from gcs_planner.turns import turn_radius_m

        return turn_radius_m(speed_mps, self.bank_limit_deg)

    def takeoff_gradient(self) -> float | None:
        """Height gained over ground run in the first measured takeoff (None: vertical)."""
        if not self.takeoff_table or self.takeoff_table[0].distance_m <= 0.0:
            return None
        first = self.takeoff_table[0]
        return first.alt_m / first.distance_m

    def tas_ratio_at(self, alt_amsl_m: np.ndarray | float) -> np.ndarray:
        """True airspeed (calm air: ground speed) over the commanded speed at the given
        altitudes AMSL (any shape)."""
        alt = np.asarray(alt_amsl_m, dtype=np.float64)
        if self.tas_exponent == 0.0:
            return np.full(alt.shape, self.airspeed_scale)
        return self.airspeed_scale * eas_to_tas(alt) ** self.tas_exponent

    def takeoff(self, alt_m: float) -> tuple[float, float]:
        """(time_s, ground distance_m) of a takeoff to `alt_m` above home."""
        if not self.takeoff_table:
            return self.takeoff_delay_s + alt_m / self.climb_rate_mps, 0.0
        alts = np.array([s.alt_m for s in self.takeoff_table])
        times = np.array([s.time_s for s in self.takeoff_table])
        dists = np.array([s.distance_m for s in self.takeoff_table])
        if alt_m <= alts[-1] or len(alts) == 1:
            return float(np.interp(alt_m, alts, times)), float(np.interp(alt_m, alts, dists))
        k = (alt_m - alts[-1]) / (alts[-1] - alts[-2])
        return (float(times[-1] + k * (times[-1] - times[-2])),
                float(dists[-1] + k * (dists[-1] - dists[-2])))


def px4_corner_speed_mps(theta_rad: float, profile: VehicleProfile,
                         radius_m: float | None = None) -> float:
    """PX4's multicopter speed cap at a waypoint where the heading changes by theta_rad:
    the speed on the circle tangent to both legs within the acceptance radius at the
    lateral acceleration MPC_XY_TRAJ_P * MPC_ACC_HOR, sqrt(a r tan(alpha / 2)) with alpha
    = pi - theta the angle between the legs (inf on a straight line or with no term).
    radius_m: the waypoint's acceptance radius (None: the profile's waypoint radius)."""
    if profile.corner_cap_accel_mps2 <= 0.0 or theta_rad <= 0.0:
        return math.inf
    r = profile.waypoint_radius_m() if radius_m is None else radius_m
    return math.sqrt(profile.corner_cap_accel_mps2 * r / math.tan(min(theta_rad, math.pi) / 2.0))


# ArduPlane / ArduCopter SITL (4.8-dev, default airframes), measured with
# bench/calibrate_ardupilot.py: data, method and residuals in docs/calibration.md.
FIXED_WING = VehicleProfile(
    vehicle_type="fixed_wing",
    speed_type="airspeed",
    takeoff_pitch_deg=15.0,  # ArduPlane's usual minimum takeoff pitch (QGC's default too)
    # full-throttle climb to 50 / 100 / 150 m above home at 584 m AMSL: time from AUTO to
    # the end of the climb, ground distance from the launch point
    takeoff_table=(
        TakeoffSample(alt_m=50.0, time_s=8.88, distance_m=168.0),
        TakeoffSample(alt_m=100.0, time_s=13.72, distance_m=301.0),
        TakeoffSample(alt_m=150.0, time_s=18.73, distance_m=440.0),
    ),
    # below 50 m the table has no sample (the launch phase dominates); above 150 m it is
    # extrapolated, so stay near the measured range
    takeoff_alt_range_m=(50.0, 300.0),
    climb_rate_mps=0.0,
    acceleration_mps2=None,
    speed_limits_mps=(8.0, 100.0),  # ArduPlane AIRSPEED_MIN / AIRSPEED_MAX parameter ranges
    acceptance_radius_m=50.0,
    acceptance_time_s=1.0,  # ~50 m at the paper's 40-60 m/s, ArduPlane's usual radius
    loiter_radius_m=80.0,
    # SITL's simulated pitot reads TAS / (TAS/EAS)^2 (docs/calibration.md): measured
    # exponent 2, where a real aircraft's is 1 (physics)
    tas_exponent=2.0,
    airspeed_scale=0.9987,
    residual_s=1.1,  # the largest |measured - model| of the calibration flights
    climb_out_speed_mps=26.48,  # equivalent airspeed at the end of the climb
    speed_settle_s=6.99,
    bank_limit_deg=45.0,  # ArduPlane's ROLL_LIMIT_DEG default
)

MULTIROTOR = VehicleProfile(
    vehicle_type="multirotor",
    speed_type="ground_speed",
    takeoff_pitch_deg=None,
    takeoff_table=(),
    takeoff_alt_range_m=(10.0, 300.0),
    climb_rate_mps=2.5,  # ArduCopter WP_SPD_UP default, as measured
    descent_rate_mps=1.5,  # ArduCopter WPNAV_SPEED_DN default
    horizontal_speed=True,  # WPNAV_SPEED is horizontal (docs/calibration.md)
    acceleration_mps2=2.168,
    speed_limits_mps=(0.5, 20.0),  # ArduCopter WP_SPD range is 0.2-20 m/s
    # the SITL quad's top speed (30 deg lean against its drag) is 10.2 m/s on a level leg:
    # a faster DO_CHANGE_SPEED is accepted but not flown; at 10 m/s a descending leg
    # already falls behind (1.2 s on 55 m over 400 m), at 9.5 it does not
    # (docs/calibration.md)
    top_speed_mps=9.5,
    acceptance_radius_m=2.0,  # ArduCopter WP_RADIUS_M default
    acceptance_time_s=None,
    loiter_radius_m=0.0,
    tas_exponent=0.0,
    airspeed_scale=1.0,
    # the largest |measured - model| of the calibration flights: 0.31 s, but 1.48 s for
    # the one with legs too steep for the vertical speed limits
    residual_s=0.35,
    vertical_limit_residual_s=1.5,
    takeoff_delay_s=5.65,
    start_stop_s=3.29,
    corner_s_per_rad_mps=0.3374,
    corner_free_speed_mps=3.38,
    corner_free_rad=0.34,  # 19.5 deg
)

# The paper's model (sec. 3.3): a point mass flying its path at constant ground speed from
# t = 0, no takeoff phase, no acceptance radius: arrival = L / v, window [L/vmax, L/vmin].
# The planner schedules its own polylines with it (`gcs_planner.planner.solve`); it is
# no vehicle a mission is exported for, so it is not in PROFILES.
POINT_MASS = VehicleProfile(
    vehicle_type="point_mass",
    speed_type="ground_speed",
    takeoff_pitch_deg=None,
    takeoff_table=(),
    takeoff_alt_range_m=(0.0, 0.0),
    climb_rate_mps=math.inf,
    acceleration_mps2=None,
    speed_limits_mps=(0.0, math.inf),
    acceptance_radius_m=0.0,
    acceptance_time_s=None,
    loiter_radius_m=0.0,
    tas_exponent=0.0,
    airspeed_scale=1.0,
    residual_s=0.0,
)

# PX4 SITL (PX4 main 1.17.0-dev, SIH `quadx`), fitted by bench/calibrate_px4.py at speed factor 1
# (docs/calibration.md "PX4 multicopter"): NAV_TAKEOFF climbs vertically, not linearly in
# the altitude (ramped; faster than MPC_TKO_SPEED above a few metres), then the quad turns
# to face the first waypoint (3.5 s, folded into the takeoff times) and accelerates at an
# effective 2.45 m/s^2 (jerk-limited); the cruise holds DO_CHANGE_SPEED's ground speed; a
# waypoint counts as reached at its param2 radius (NAV_ACC_RAD when 0).
PX4_QUAD_FACE_S = 3.5
PX4_MULTIROTOR = VehicleProfile(
    vehicle_type="multirotor",
    speed_type="ground_speed",
    takeoff_pitch_deg=None,
    takeoff_table=(
        # measured at speed factor 1 (at 4 the run-to-run noise was 3.5 s: 20.2 / 25.45
        # / 35.2 s then)
        TakeoffSample(alt_m=20.0, time_s=18.09 + PX4_QUAD_FACE_S, distance_m=0.0),
        TakeoffSample(alt_m=40.0, time_s=25.17 + PX4_QUAD_FACE_S, distance_m=0.0),
        TakeoffSample(alt_m=60.0, time_s=31.06 + PX4_QUAD_FACE_S, distance_m=0.0),
    ),
    takeoff_alt_range_m=(20.0, 300.0),  # below 20 m not measured
    climb_rate_mps=0.0,
    acceleration_mps2=2.45,
    speed_limits_mps=(0.5, 12.0),  # MPC_XY_VEL_MAX
    acceptance_radius_m=2.0,  # NAV_ACC_RAD
    acceptance_time_s=None,
    loiter_radius_m=0.0,
    tas_exponent=0.0,
    airspeed_scale=1.0,
    # not modelled: mid-leg ground speed 0.94-0.99 of the command, sharp (80 deg)
    # corners' extra loss, a takeoff that is 7-8 s shorter at SIH speed factor 2 than at
    # 1; the same mission flown again moves 1-2 s. With the corner term, three planned
    # PX4 quads arrived 1.1-2.9 s apart (four runs); before it 3.1-5.7 s, the largest
    # kept here (docs/calibration.md "PX4 multicopter")
    residual_s=6.0,
    # corners (docs/calibration.md "PX4 multicopter", corners): PX4's cap with
    # MPC_XY_TRAJ_P 0.5 * MPC_ACC_HOR 3 m/s^2 (this build's defaults) at the 10 m the
    # export writes into the intermediate waypoints (PX4's NAV_ACC_RAD of 2 m lets a
    # quad pass a waypoint unaccepted and drift away from it on this build), 0.38 s lost
    # per m/s above the cap (bench/calibrate_px4.py --corners --radius 10)
    corner_cap_accel_mps2=1.5,
    corner_cap_s_per_mps=0.38,
    waypoint_acceptance_m=10.0,
    autopilot="px4",
)

# PX4 SITL, SIH `airplane` (docs/calibration.md "PX4 fixed wing"): the takeoff climbs at
# full throttle and FW_TKO_PITCH_MIN (10 deg) at ~12.5 m/s whatever the commanded speed:
# 30 / 60 m took ~13 / ~25 s over ~165 / ~316 m. DO_CHANGE_SPEED's airspeed within
# FW_AIRSPD_MIN..MAX (10..20 m/s). The cruise is not calibrated: on this SIH build the
# plane stalls when a runway takeoff hands over to the mission; launched (RWTO_TKOFF 0,
# no launch detection) it flies, at 0.89-0.99 of the command (docs/calibration.md).
PX4_FIXED_WING = VehicleProfile(
    vehicle_type="fixed_wing",
    speed_type="airspeed",
    takeoff_pitch_deg=None,  # PX4 does not keep NAV_TAKEOFF's pitch: FW_TKO_PITCH_MIN
    takeoff_table=(
        TakeoffSample(alt_m=30.0, time_s=13.0, distance_m=165.0),
        TakeoffSample(alt_m=60.0, time_s=25.0, distance_m=316.0),
    ),
    takeoff_alt_range_m=(30.0, 200.0),
    climb_rate_mps=0.0,
    acceleration_mps2=None,
    speed_limits_mps=(10.0, 20.0),  # FW_AIRSPD_MIN / FW_AIRSPD_MAX
    # the SIH airplane (0.3 kg, SIH_T_MAX 6 N) tops out near 13.7 m/s at full throttle in
    # level flight and held a 12.9 m/s command at 85-95 % (docs/calibration.md "PX4
    # fixed wing"): no window is planned above 12.5
    top_speed_mps=12.5,
    acceptance_radius_m=10.0,  # NAV_ACC_RAD
    acceptance_time_s=None,
    loiter_radius_m=80.0,  # NAV_LOITER_RAD
    tas_exponent=0.0,
    airspeed_scale=1.0,
    residual_s=3.0,
    bank_limit_deg=50.0,  # PX4 FW_R_LIM default
    autopilot="px4",
)

PROFILES: dict[str, VehicleProfile] = {"fixed_wing": FIXED_WING, "multirotor": MULTIROTOR}


def profile_for(vehicle_type: str) -> VehicleProfile:
    try:
        return PROFILES[vehicle_type]
    except KeyError:
        raise ValueError(
            f"vehicle_type {vehicle_type!r} has no profile; known: {sorted(PROFILES)}"
        ) from None


# The per-UAV `vehicle` of a scenario (gcs_planner.scenario.VehicleName) -> its profile.
VEHICLES: dict[str, VehicleProfile] = {
    "arduplane": FIXED_WING,
    "arducopter": MULTIROTOR,
    "px4-plane": PX4_FIXED_WING,
    "px4-quad": PX4_MULTIROTOR,
}


def uav_profile(vehicle: str | None, vehicle_type: str) -> VehicleProfile:
    """A UAV's profile: its named `vehicle`, else the ArduPilot profile of the
    mission's vehicle type."""
    if vehicle is None:
        return profile_for(vehicle_type)
    try:
        return VEHICLES[vehicle]
    except KeyError:
        raise ValueError(f"vehicle {vehicle!r} has no profile; known: {sorted(VEHICLES)}"
                         ) from None


def with_bank_limit(profile: VehicleProfile, bank_deg: float | None) -> VehicleProfile:
    """`profile` turning at `bank_deg` (a scenario's limits.max_bank_deg), or as it is
    when None."""
    if bank_deg is None or profile.bank_limit_deg == bank_deg:
        return profile
    return replace(profile, bank_limit_deg=float(bank_deg))
