"""Scenario file, version 1 (README "Scenario file"), as strict pydantic models.

Coordinates are local: `x_km` east, `y_km` north (azimuthal equidistant around
`origin`), `z_m` above the origin's datum. Unknown fields, wrong types (a string
where a number belongs), NaN and infinities are refused with the field's path.

One module over 400 lines on purpose: the models of one file format, whose
cross-field checks (fleet against bounds and terrain, geodetic points against the
origin) need every part of it; split, each part would import all the others.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    StrictFloat,
    StrictInt,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from gcs_planner.vehicles import PROFILES

# A number from JSON: an int or a float, never a string or a bool; NaN/inf refused.
Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Point3 = tuple[Num, Num, Num]
Point2 = tuple[Num, Num]

# How far below the terrain a start or target may lie and still count as "on the
# ground" (eq. (1) puts z = 0 up to ~2.2 m under the base surface: docs/model.md "Encoding").
GROUND_TOLERANCE_M = 5.0
# Plausibility limit for speeds: catches km/h or knots typed as m/s.
MAX_SPEED_MPS = 150.0
# UAVs in one scenario: the planner's pairwise terms are pruned by space-time boxes
# (costs/sweep.py), so the cost grows about linearly; 256 plan in minutes on one core.
MAX_FLEET = 256
UAV_ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,31}$"
# UAV ids name files (<id>.waypoints, <id>.plan) that operators open on Windows:
# these device names cannot be files there, whatever the extension.
WINDOWS_RESERVED_NAMES = frozenset(
    {"CON", "PRN", "AUX", "NUL"} | {f"{p}{i}" for p in ("COM", "LPT") for i in range(1, 10)}
)
# Altitudes beyond this are no UAV's (and would make the <= 100 m sampling of the
# verification unbounded).
MAX_ABS_Z_M = 20000.0
# Eq. (1)'s coefficients are metres (amplitudes) or rad/km (a, d, f): the paper's are
# 0.01..1; anything this large is a unit mistake, not a terrain.
MAX_ABS_BASE_COEFFICIENT = 1000.0
# Mean length of a degree of latitude (WGS84 meridian: 110.57 km at the equator,
# 111.69 km at the poles); enough to tell whether the bounds reach a pole.
KM_PER_DEG_LAT = 111.0
# A peak narrower than this (km) falls between the verification's 100 m samples.
MIN_SLOPE_KM = 0.05

Algorithm = Literal["mp-cgwo", "cgwo", "gwo", "mp-gwo", "pso", "de"]
ALGORITHMS: tuple[str, ...] = ("mp-cgwo", "cgwo", "gwo", "mp-gwo", "pso", "de")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _check_interval(name: str, lo: float, hi: float) -> None:
    if not lo < hi:
        raise ValueError(f"{name} must be [min, max] with min < max, got [{lo}, {hi}]")


class Origin(_Strict):
    """WGS84 position of the local frame's origin; altitude AMSL of z_m = 0."""

    lat_deg: Annotated[Num, Field(ge=-89.0, le=89.0)]
    lon_deg: Annotated[Num, Field(ge=-180.0, le=180.0)]
    alt_amsl_m: Annotated[Num, Field(ge=-500.0, le=9000.0)]


class Bounds(_Strict):
    """The planning space: x_km, y_km, z_m as [min, max]."""

    x_km: Point2
    y_km: Point2
    z_m: Point2

    @model_validator(mode="after")
    def _ordered(self) -> Bounds:
        _check_interval("x_km", *self.x_km)
        _check_interval("y_km", *self.y_km)
        _check_interval("z_m", *self.z_m)
        # Ground distances far beyond this leave the azimuthal equidistant frame
        # useless for flight (and the paper's 100 km well behind).
        for name, (lo, hi) in (("x_km", self.x_km), ("y_km", self.y_km)):
            if max(abs(lo), abs(hi)) > 2000.0:
                raise ValueError(f"{name} reaches {max(abs(lo), abs(hi))} km; limit is 2000 km")
        if max(abs(self.z_m[0]), abs(self.z_m[1])) > MAX_ABS_Z_M:
            raise ValueError(f"z_m reaches {max(abs(self.z_m[0]), abs(self.z_m[1])):.6g} m; "
                             f"limit is {MAX_ABS_Z_M:.0f} m (z_m is in metres)")
        return self

    def contains(self, p: tuple[float, float, float]) -> bool:
        return (
            self.x_km[0] <= p[0] <= self.x_km[1]
            and self.y_km[0] <= p[1] <= self.y_km[1]
            and self.z_m[0] <= p[2] <= self.z_m[1]
        )


class BaseTerrain(_Strict):
    """Coefficients a..g of eq. (1)."""

    a: Num
    b: Num
    c: Num
    d: Num
    e: Num
    f: Num
    g: Num

    @field_validator("a", "b", "c", "d", "e", "f", "g")
    @classmethod
    def _plausible(cls, v: float) -> float:
        if abs(v) > MAX_ABS_BASE_COEFFICIENT:
            raise ValueError(f"{v:.6g} is beyond +/-{MAX_ABS_BASE_COEFFICIENT:.0f} "
                             "(eq. 1 coefficients are of order 0.01..1)")
        return v


class Peak(_Strict):
    """One peak of eq. (2) (Table 1): height h(i), centre (x0i, y0i), slope (xsi, ysi)."""

    height_m: Annotated[Num, Field(gt=0.0, le=9000.0)]
    center_km: Point2
    slope_km: Point2

    @field_validator("slope_km")
    @classmethod
    def _positive_slope(cls, v: tuple[float, float]) -> tuple[float, float]:
        if min(v) <= 0.0:
            raise ValueError(f"slopes must be > 0 km, got {list(v)}")
        if min(v) < MIN_SLOPE_KM:
            raise ValueError(f"slopes must be >= {MIN_SLOPE_KM} km (they are in km, not m), "
                             f"got {list(v)}")
        return v


class Terrain(_Strict):
    """The paper's analytic terrain, eq. (1)-(3)."""

    base: BaseTerrain
    peaks: Annotated[list[Peak], Field(max_length=200)]


DEM_ID_PATTERN = r"^[0-9a-f]{64}$"


class DemSource(_Strict):
    """A DEM file: `path` relative to the scenario file (absolute once validated), or
    `id` of a DEM uploaded to the service (POST /terrain). Heights above the geoid."""

    path: Annotated[str, Field(strict=True, min_length=1, max_length=4096)] | None = None
    id: Annotated[str, Field(strict=True, pattern=DEM_ID_PATTERN)] | None = None
    vertical_datum: Literal["egm96", "egm2008", "ellipsoid"] = "egm96"

    @model_validator(mode="after")
    def _one_source(self) -> DemSource:
        if (self.path is None) == (self.id is None):
            raise ValueError("give exactly one of path (a file) and id (an uploaded DEM)")
        if self.vertical_datum == "ellipsoid":
            raise ValueError("vertical_datum: heights above the WGS84 ellipsoid are not used: "
                             "MAVLink's AMSL altitudes are above the geoid; convert the DEM to "
                             "EGM96/EGM2008 heights first (e.g. gdalwarp with a geoid grid)")
        return self


class DemTerrainSpec(_Strict):
    """`"terrain": {"dem": {...}}`: the terrain is a DEM (docs/model.md "DEM terrain")."""

    dem: DemSource


def _terrain_kind(v: object) -> str:
    if isinstance(v, dict):
        return "dem" if "dem" in v else "analytic"
    return "dem" if isinstance(v, DemTerrainSpec) else "analytic"


TerrainSpec = Annotated[
    Annotated[Terrain, Tag("analytic")] | Annotated[DemTerrainSpec, Tag("dem")],
    Discriminator(_terrain_kind),
]


class GeodeticPoint(_Strict):
    """A start or target in WGS84: `alt_m` above the ground (agl) or the geoid (amsl)."""

    lat_deg: Annotated[Num, Field(ge=-89.0, le=89.0)]
    lon_deg: Annotated[Num, Field(ge=-180.0, le=180.0)]
    alt_m: Annotated[Num, Field(ge=-500.0, le=MAX_ABS_Z_M)]
    alt_ref: Literal["agl", "amsl"]


def _point_kind(v: object) -> str:
    return "geodetic" if isinstance(v, dict | GeodeticPoint) else "local"


# A start or target: local [x_km, y_km, z_m], or geodetic in the input (made local
# before validation by gcs_planner/geography.py; so a validated UAV's are Point3).
PointIn = Annotated[
    Annotated[Point3, Tag("local")] | Annotated[GeodeticPoint, Tag("geodetic")],
    Discriminator(_point_kind),
]


# Which autopilot and airframe a UAV is (its vehicle profile, gcs_planner.vehicles.VEHICLES):
# the timing model and the mission's conventions follow it. None: ArduPilot, of the
# mission's vehicle_type.
VehicleName = Literal["arduplane", "arducopter", "px4-plane", "px4-quad"]


class UAV(_Strict):
    """One vehicle: start and target as [x_km, y_km, z_m], speed range, safe height,
    and optionally which autopilot/airframe it is (`vehicle`)."""

    id: Annotated[str, Field(strict=True, pattern=UAV_ID_PATTERN)]
    start: PointIn
    target: PointIn
    speed_mps: Point2
    safe_height_m: Annotated[Num, Field(ge=0.0)]
    # Longest hold (loiter after takeoff) this UAV may fly to meet the common arrival
    # time; None: the mission's max_hold_s. 0: it may not hold.
    max_hold_s: Annotated[Num, Field(ge=0.0, le=86400.0)] | None = None
    vehicle: VehicleName | None = None

    @field_validator("id")
    @classmethod
    def _portable_file_name(cls, v: str) -> str:
        if v.split(".")[0].upper() in WINDOWS_RESERVED_NAMES:
            raise ValueError(f"{v!r} names its mission files, and {v.split('.')[0]!r} is a "
                             "reserved device name on Windows: choose another id")
        return v

    @field_validator("speed_mps")
    @classmethod
    def _speed_range(cls, v: tuple[float, float]) -> tuple[float, float]:
        vmin, vmax = v
        if vmin <= 0.0:
            raise ValueError(f"vmin must be > 0 m/s, got {vmin}")
        if vmin > vmax:
            raise ValueError(f"vmin {vmin} m/s is greater than vmax {vmax} m/s")
        if vmax > MAX_SPEED_MPS:
            raise ValueError(
                f"vmax {vmax} m/s is above {MAX_SPEED_MPS} m/s: speeds are in m/s, not km/h or kn"
            )
        return v


class Weights(_Strict):
    """w1..w5 of eq. (4); they must sum to 1."""

    fuel: Annotated[Num, Field(ge=0.0, le=1.0)]
    angle: Annotated[Num, Field(ge=0.0, le=1.0)]
    height: Annotated[Num, Field(ge=0.0, le=1.0)]
    threat: Annotated[Num, Field(ge=0.0, le=1.0)]
    coop: Annotated[Num, Field(ge=0.0, le=1.0)]

    @model_validator(mode="after")
    def _sum_to_one(self) -> Weights:
        total = self.fuel + self.angle + self.height + self.threat + self.coop
        if not math.isclose(total, 1.0, abs_tol=1e-6):
            raise ValueError(f"weights must sum to 1 (eq. 4), they sum to {total:.6g}")
        return self


# The paper's settings (section 4.1): 20 wolves, 150 iterations, 10 waypoints,
# weights 0.3/0.2/0.1/0.2/0.2.
PAPER_WEIGHTS = Weights(fuel=0.3, angle=0.2, height=0.1, threat=0.2, coop=0.2)


class PlannerSettings(_Strict):
    algorithm: Algorithm = "mp-cgwo"
    population: Annotated[StrictInt, Field(ge=4, le=500)] = 20
    iterations: Annotated[StrictInt, Field(ge=1, le=5000)] = 150
    waypoints: Annotated[StrictInt, Field(ge=1, le=100)] = 10
    seed: Annotated[StrictInt, Field(ge=0, le=2**63 - 1)] = 0
    weights: Weights = PAPER_WEIGHTS
    # Time cooperation, eq. (11)-(12): "hold-aware" opens the window of every UAV that
    # may hold (it can always arrive later), so no UAV lengthens its path to lose time;
    # "paper" scores the windows [L / vmax, L / vmin] as printed (Table 4).
    coop: Literal["hold-aware", "paper"] = "hold-aware"


# One name per vehicle profile (gcs_planner/vehicles.py, PROFILES): a new profile there
# is a new accepted mission.vehicle_type, nothing else to edit.
VehicleType = Literal[tuple(PROFILES)]  # type: ignore[valid-type]
AltitudeFrame = Literal["relative", "amsl", "terrain"]
EndAction = Literal["none", "loiter", "rtl", "land"]


class MissionSettings(_Strict):
    """How plans become MAVLink missions (fields added to schema v1)."""

    vehicle_type: VehicleType = "fixed_wing"
    altitude_frame: AltitudeFrame = "relative"
    end_action: EndAction = "loiter"
    # Target acceptance radius written into the target's NAV_WAYPOINT param2; None
    # takes the vehicle profile's value.
    acceptance_radius_m: Annotated[StrictFloat | StrictInt, Field(gt=0.0, le=1000.0)] | None = None
    # Where the fleet's time windows do not meet: loiter the early UAVs, or refuse.
    window_gap: Literal["loiter", "refuse"] = "loiter"
    # "spline": interior legs replaced by a Catmull-Rom spline through the waypoints,
    # points_per_leg points a leg, clearance re-verified (mission_export/smoothing.py).
    smoothing: Literal["none", "spline"] = "none"
    points_per_leg: Annotated[StrictInt, Field(ge=1, le=20)] = 4
    # Longest hold a UAV may fly (window_gap "loiter"); None: no limit. A UAV's own
    # max_hold_s overrides it.
    max_hold_s: Annotated[Num, Field(ge=0.0, le=86400.0)] | None = None


class Limits(_Strict):
    """What a flyable plan must satisfy (checked by `verification.verify_tracks`).

    Defaults suit a fixed-wing UAV at 40-60 m/s; docs/model.md says why.
    """

    # Minimum height above the terrain once the takeoff climb is over.
    min_clearance_m: Annotated[Num, Field(ge=0.0, le=5000.0)] = 30.0
    # Steepest climb / dive of any cruise segment, degrees from the horizontal.
    max_climb_deg: Annotated[Num, Field(gt=0.0, lt=90.0)] = 10.0
    max_dive_deg: Annotated[Num, Field(gt=0.0, lt=90.0)] = 10.0
    # Minimum 3-D distance between any two UAVs flying their schedules.
    min_separation_m: Annotated[Num, Field(ge=0.0, le=100000.0)] = 100.0
    # UAVs sent to one target (targets closer than this) arrive there together by
    # design (the paper's Case 2): they are not checked against each other inside
    # this distance of that target.
    shared_target_radius_m: Annotated[Num, Field(ge=0.0, le=100000.0)] = 2000.0
    # Largest allowed difference between the UAVs' arrival times.
    max_arrival_spread_s: Annotated[Num, Field(ge=0.0, le=3600.0)] = 5.0
    # Bank limit of the turns (fixed wing: R = v^2 / (g tan(bank))); None: the vehicle
    # type's profile's (gcs_planner.vehicles; multirotors stop and turn).
    max_bank_deg: Annotated[Num, Field(gt=0.0, lt=90.0)] | None = None


Position = tuple[Num, Num] | tuple[Num, Num, Num]  # GeoJSON: lon, lat (, altitude ignored)
Ring = Annotated[list[Position], Field(min_length=4, max_length=10_000)]
MAX_ZONES = 200
MAX_ZONE_VERTICES = 20_000


def _check_ring(ring: list) -> None:
    if tuple(ring[0][:2]) != tuple(ring[-1][:2]):
        raise ValueError("a linear ring must end where it starts (RFC 7946 3.1.6)")
    for p in ring:
        if not (-180.0 <= p[0] <= 180.0 and -89.0 <= p[1] <= 89.0):
            raise ValueError(f"position {list(p)} is not [lon, lat] in degrees "
                             "(lon -180..180, lat -89..89)")


class PolygonGeometry(_Strict):
    type: Literal["Polygon"]
    coordinates: Annotated[list[Ring], Field(min_length=1, max_length=100)]

    @field_validator("coordinates")
    @classmethod
    def _rings(cls, v: list) -> list:
        for ring in v:
            _check_ring(ring)
        return v


class MultiPolygonGeometry(_Strict):
    type: Literal["MultiPolygon"]
    coordinates: Annotated[list[Annotated[list[Ring], Field(min_length=1, max_length=100)]],
                           Field(min_length=1, max_length=100)]

    @field_validator("coordinates")
    @classmethod
    def _rings(cls, v: list) -> list:
        for polygon in v:
            for ring in polygon:
                _check_ring(ring)
        return v


class ZoneProperties(BaseModel):
    """A no-fly feature's properties: floor_m / ceiling_m AMSL (absent: from the ground /
    unlimited); other GeoJSON properties are kept as they are."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)

    name: Annotated[str, Field(strict=True, max_length=100)] | None = None
    floor_m: Annotated[Num, Field(ge=-500.0, le=MAX_ABS_Z_M)] | None = None
    ceiling_m: Annotated[Num, Field(ge=-500.0, le=MAX_ABS_Z_M)] | None = None

    @model_validator(mode="after")
    def _ordered(self) -> ZoneProperties:
        if self.floor_m is not None and self.ceiling_m is not None and (
                self.floor_m >= self.ceiling_m):
            raise ValueError(f"floor_m {self.floor_m} must be below ceiling_m {self.ceiling_m}")
        return self


class NoFlyFeature(_Strict):
    type: Literal["Feature"]
    geometry: Annotated[PolygonGeometry | MultiPolygonGeometry, Field(discriminator="type")]
    properties: ZoneProperties | None = None
    id: Annotated[str, Field(strict=True, max_length=100)] | StrictInt | None = None


class NoFlyZones(_Strict):
    """`"no_fly"`: a GeoJSON FeatureCollection of Polygons and MultiPolygons (lon, lat)."""

    type: Literal["FeatureCollection"]
    features: Annotated[list[NoFlyFeature], Field(max_length=MAX_ZONES)]

    @model_validator(mode="after")
    def _size(self) -> NoFlyZones:
        n = 0
        for f in self.features:
            g = f.geometry
            for polygon in ([g.coordinates] if g.type == "Polygon" else g.coordinates):
                n += sum(len(ring) for ring in polygon)
        if n > MAX_ZONE_VERTICES:
            raise ValueError(f"{n} positions in all; at most {MAX_ZONE_VERTICES} "
                             "(simplify the zones)")
        return self


class LatLon(_Strict):
    lat_deg: Annotated[Num, Field(ge=-89.0, le=89.0)]
    lon_deg: Annotated[Num, Field(ge=-180.0, le=180.0)]


class ThreatZone(_Strict):
    """A circular threat zone: a cylinder of radius_m from the ground up to height_m
    AMSL (as the no-fly ceilings); no flight inside it."""

    center: LatLon
    radius_m: Annotated[Num, Field(gt=0.0, le=200_000.0)]
    height_m: Annotated[Num, Field(ge=-500.0, le=MAX_ABS_Z_M)]


# A surface wind beyond this is a storm no small UAV flies in, or a unit mistake.
MAX_WIND_MPS = 40.0


class WindSettings(_Strict):
    """A constant wind over the whole area: speed, and the direction it blows FROM in
    degrees true (meteorology: 270 is a west wind, blowing towards the east)."""

    speed_mps: Annotated[Num, Field(ge=0.0)]
    from_deg: Annotated[Num, Field(ge=0.0, le=360.0)]

    @field_validator("speed_mps")
    @classmethod
    def _plausible_wind(cls, v: float) -> float:
        if v > MAX_WIND_MPS:
            raise ValueError(f"{v:.6g} m/s is above {MAX_WIND_MPS:.0f} m/s: the wind speed is "
                             "in m/s, not km/h or kn")
        return v


class Scenario(_Strict):
    version: Literal[1]
    name: Annotated[str, Field(strict=True, min_length=1, max_length=100)]
    origin: Origin
    bounds: Bounds
    terrain: TerrainSpec
    fleet: Annotated[list[UAV], Field(min_length=1)]
    planner: PlannerSettings = PlannerSettings()
    mission: MissionSettings = MissionSettings()
    limits: Limits = Limits()
    no_fly: NoFlyZones | None = None
    threats: Annotated[list[ThreatZone], Field(max_length=MAX_ZONES)] = []
    wind: WindSettings | None = None

    @model_validator(mode="before")
    @classmethod
    def _geography(cls, data: object, info: ValidationInfo) -> object:
        """DEM path resolved, origin and bounds derived, geodetic points made local
        (gcs_planner/geography.py)."""
        if not isinstance(data, dict):
            return data
        from gcs_planner.geography import resolve_geography

        return resolve_geography(data, info.context or {})

    def bank_limits_deg(self) -> list[float | None]:
        """Per UAV, its turns' bank limit (None: it may stop and turn)."""
        from gcs_planner.turns import bank_limit_deg

        return [bank_limit_deg(self.mission.vehicle_type, self.limits.max_bank_deg, u.vehicle)
                for u in self.fleet]

    def hold_limits_s(self) -> list[float]:
        """Per UAV, the longest hold it may fly (inf: no limit; 0: none)."""
        if self.mission.window_gap != "loiter":
            return [0.0] * len(self.fleet)
        fleet_cap = math.inf if self.mission.max_hold_s is None else self.mission.max_hold_s
        return [fleet_cap if u.max_hold_s is None else float(u.max_hold_s) for u in self.fleet]

    @field_validator("fleet", mode="before")
    @classmethod
    def _fleet_size(cls, v: object) -> object:
        # Before the UAVs are validated: a huge list is refused at once, by its length.
        if isinstance(v, list) and len(v) > MAX_FLEET:
            raise ValueError(f"{len(v)} UAVs; a scenario plans at most {MAX_FLEET}"
                             " (split the fleet into several scenarios)")
        return v

    @model_validator(mode="after")
    def _fleet_consistent(self) -> Scenario:
        from gcs_planner.terrain import (  # here: terrain.py imports this module
            TerrainCoverageError,
            terrain_for,
        )

        # The azimuthal equidistant frame runs through a pole and out the other side; an
        # autopilot's lat/lon navigation (longitude scaled by cos(lat)) breaks down there.
        reach_km = max(math.hypot(x, y) for x in self.bounds.x_km for y in self.bounds.y_km)
        pole_km = KM_PER_DEG_LAT * (90.0 - abs(self.origin.lat_deg))
        if reach_km >= pole_km:
            raise ValueError(
                f"bounds reach {reach_km:.0f} km from the origin, and the "
                f"{'north' if self.origin.lat_deg >= 0 else 'south'} pole is {pole_km:.0f} km "
                "away: a planning area may not contain or cross a pole")
        seen: dict[str, str] = {}
        for uav in self.fleet:
            if uav.id in seen.values():
                raise ValueError(f"fleet: duplicate UAV id {uav.id!r}")
            # <id>.waypoints of "uav1" and "UAV1" are one file on Windows and macOS
            other = seen.get(uav.id.casefold())
            if other is not None:
                raise ValueError(f"fleet: UAV ids {other!r} and {uav.id!r} differ only in case; "
                                 "their mission files would collide on case-insensitive "
                                 "file systems (Windows, macOS)")
            seen[uav.id.casefold()] = uav.id
        from gcs_planner.vehicles import VEHICLES

        for i, uav in enumerate(self.fleet):
            kind = VEHICLES[uav.vehicle].vehicle_type if uav.vehicle else None
            if kind is not None and kind != self.mission.vehicle_type:
                raise ValueError(
                    f"fleet.{i}.vehicle ({uav.id}): {uav.vehicle!r} is a {kind} vehicle but "
                    f"mission.vehicle_type is {self.mission.vehicle_type!r} (a fleet shares "
                    "one vehicle type; its UAVs may differ in autopilot)")
            if uav.vehicle is not None and VEHICLES[uav.vehicle].autopilot == "px4" and \
                    self.mission.altitude_frame == "terrain":
                raise ValueError(
                    f"fleet.{i}.vehicle ({uav.id}): PX4 refuses the terrain altitude frame "
                    "(MAV_MISSION_UNSUPPORTED_FRAME): use mission.altitude_frame "
                    "\"relative\" or \"amsl\"")
        try:
            model = terrain_for(self)
        except TerrainCoverageError as exc:
            raise ValueError(str(exc)) from None
        from gcs_planner.airspace import airspace_for

        airspace = airspace_for(self)
        for i, uav in enumerate(self.fleet):
            for field in ("start", "target"):
                p = getattr(uav, field)
                where = f"fleet.{i}.{field} ({uav.id})"
                if isinstance(p, GeodeticPoint):
                    raise ValueError(f"{where}: a geodetic point needs an origin, or a DEM "
                                     "or other geodetic points to derive it from")
                if not self.bounds.contains(p):
                    raise ValueError(
                        f"{where} {list(p)} is outside bounds x_km {list(self.bounds.x_km)}, "
                        f"y_km {list(self.bounds.y_km)}, z_m {list(self.bounds.z_m)}"
                    )
                ground = float(model.height(p[0], p[1]))
                depth = ground - p[2]
                if depth > GROUND_TOLERANCE_M:
                    raise ValueError(
                        f"{where} {list(p)} is {depth:.1f} m below the terrain "
                        f"(ground {ground:.1f} m): inside a mountain"
                    )
                if airspace:
                    z = max(p[2], ground)  # a start on the ground takes off there
                    k = int(airspace.zone_at(np.array([p[0]]), np.array([p[1]]),
                                             np.array([z]))[0])
                    if k >= 0:
                        raise ValueError(f"{where} {list(p)} is inside "
                                         f"{airspace.zones[k].name}: a UAV may not start or "
                                         "end in a no-fly or threat zone")
            if uav.start[:2] == uav.target[:2]:
                raise ValueError(f"fleet.{i} ({uav.id}): start and target have the same x, y")
            # a plane's speeds are through the air (a multirotor's over the ground: the
            # export checks the air speed that takes against the vehicle's limit)
            if self.wind is not None and self.mission.vehicle_type == "fixed_wing" \
                    and uav.speed_mps[1] <= self.wind.speed_mps:
                raise ValueError(
                    f"fleet.{i} ({uav.id}): vmax {uav.speed_mps[1]:g} m/s is not above the "
                    f"wind's {self.wind.speed_mps:g} m/s: it could not make headway into it")
        from gcs_planner.admission import input_problems  # it needs the whole scenario

        problems = input_problems(self, model)
        if problems:
            raise ValueError("\n".join(problems))
        return self


class ScenarioError(ValueError):
    """A scenario that cannot be read or is invalid; the message names the fields."""

    def __init__(self, message: str, errors: list[dict] | None = None) -> None:
        super().__init__(message)
        self.errors = errors or []


# Tags of the discriminated unions: pydantic puts them in an error's location after the
# field (terrain.analytic.base.c); the path a user wrote has none.
_UNION_TAGS = {"terrain": {"analytic", "dem"}, "start": {"local", "geodetic"},
               "target": {"local", "geodetic"}}


def _user_loc(loc: tuple) -> list[str]:
    return [str(part) for i, part in enumerate(loc)
            if not (i and str(part) in _UNION_TAGS.get(str(loc[i - 1]), ()))]


def describe_validation_error(exc: ValidationError) -> str:
    """One line per problem: `field.path: reason`."""
    lines = []
    for err in exc.errors():
        loc = ".".join(_user_loc(err["loc"]))
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"].endswith(("_type", "_parsing", "finite_number")):
            got = repr(err.get("input"))
            msg += f" (got {got[:40] + '...' if len(got) > 40 else got})"
        lines.append(f"{loc}: {msg}" if loc else msg)
    return "\n".join(lines)


def parse_scenario(data: dict | str | bytes, *, base_dir: str | Path | None = None,
                   terrain_dir: str | Path | None = None, allow_dem_path: bool = True
                   ) -> Scenario:
    """Validate a scenario from a dict or JSON text; raise ScenarioError naming the fields.

    base_dir: what a DEM's relative `path` is relative to (the scenario file's folder;
    default the working directory); terrain_dir: where uploaded DEMs (`id`) are stored;
    allow_dem_path False refuses DEM paths (a service reads no files its clients name).
    """
    context = {"base_dir": base_dir, "terrain_dir": terrain_dir,
               "allow_dem_path": allow_dem_path}
    try:
        if isinstance(data, str | bytes):
            return Scenario.model_validate_json(data, context=context)
        return Scenario.model_validate(data, context=context)
    except ValidationError as exc:
        raise ScenarioError(describe_validation_error(exc), exc.errors()) from exc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    try:
        # utf-8-sig: Windows editors (Notepad) may start the file with a byte-order mark
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text: byte {exc.start} ({raw[exc.start]:#04x}) "
                            f"{exc.reason}") from None
    try:
        json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(
            f"{p}: not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except RecursionError:
        raise ScenarioError(f"{p}: not a scenario: JSON nested too deeply") from None
    except ValueError as exc:  # an integer of thousands of digits
        reason = str(exc).split(";")[0]  # not Python's advice to raise its limit
        raise ScenarioError(f"{p}: not a scenario: a number too long to read: {reason}") from None
    return parse_scenario(text, base_dir=p.resolve().parent)
