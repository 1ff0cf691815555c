"""A scenario's geography before validation: DEM paths resolved, the origin and the
bounds derived when not given, geodetic starts and targets made local.

Runs on the raw scenario dict (`Scenario`'s "before" validator), so the rest of the
code sees one form: an absolute DEM path, an `origin`, `bounds` and local
`[x_km, y_km, z_m]` points. What it cannot derive (a field missing or invalid) it
leaves alone for the field validation to report with its path.

Derived (docs/model.md "Geodetic scenarios"):
- origin: over a DEM the centre of the raster's extent, else the mean position of
  the geodetic starts and targets; altitude 0, so z_m is AMSL.
- bounds: over a DEM the largest local box inside its extent; else the box of the
  starts and targets grown on every side by a quarter of the longest start->target
  distance (the planner's search corridor) and at least `MIN_PAD_KM`. z_m from the
  lowest ground (or point) to `CEILING_M` above the highest ground (or point).
- a geodetic point: x, y from its lat/lon; z = alt_m - origin altitude ("amsl") or
  the terrain there + alt_m ("agl").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextvars import ContextVar
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydantic import ValidationError

if TYPE_CHECKING:
    from gcs_planner.geo.frame import LocalFrame
    from gcs_planner.scenario import GeodeticPoint

Ground = Callable[[np.ndarray, np.ndarray, str], np.ndarray]

# Where DEMs uploaded to the service are (`"dem": {"id"}`), for validation without
# parse_scenario's context (the HTTP body): set per request by the service.
DEM_STORE: ContextVar[Path | None] = ContextVar("dem_store", default=None)

MIN_PAD_KM = 1.0
PAD_FRACTION = 0.25  # encoding.CORRIDOR_HALF_WIDTH: the search corridor's half-width
CEILING_M = 500.0  # the paper's planning space is 500 m high (sec. 4.1)
DERIVED_GRID = 101  # terrain samples a side when deriving z_m over an analytic terrain


def _points(data: dict) -> list[tuple[int, str, object]]:
    fleet = data.get("fleet")
    if not isinstance(fleet, list):
        return []
    return [(i, f, u[f]) for i, u in enumerate(fleet) if isinstance(u, dict)
            for f in ("start", "target") if f in u]


def _resolve_dem(dem: dict, context: dict) -> dict | None:
    """The DEM source with its path resolved; None when invalid (the field validation
    reports it, with its path)."""
    from gcs_planner.scenario import DemSource

    try:
        src = DemSource.model_validate(dem)
    except ValidationError:
        return None
    if src.path is not None:
        if not context.get("allow_dem_path", False):
            # validation without parse_scenario's context (the HTTP body): no file reads
            raise ValueError("terrain.dem.path: this service reads DEMs only by id: upload "
                             "the file with POST /terrain and give its id")
        p = Path(src.path).expanduser()
        if not p.is_absolute():
            p = Path(context.get("base_dir") or Path.cwd()) / p
    else:
        store = context.get("terrain_dir") or DEM_STORE.get()
        if store is None:
            raise ValueError(f"terrain.dem.id: {src.id}: no DEM store here (a DEM by id is "
                             "for the HTTP service; elsewhere give a path)")
        p = Path(store) / f"{src.id}.tif"
        if not p.is_file():
            raise ValueError(f"terrain.dem.id: no uploaded DEM {src.id} (POST /terrain)")
    p = p.resolve()
    if not p.is_file():
        raise ValueError(f"terrain.dem.path: {p}: no such file")
    from gcs_planner.geo.dem import DemError, dem_info

    try:
        dem_info(p)
    except DemError as exc:
        raise ValueError(f"terrain.dem.path: {exc}") from None
    # the resolved form names the file only (an uploaded DEM's file is named by its id)
    return {**src.model_dump(exclude_none=True, exclude={"id"}), "path": str(p)}


def _geodetic(value: object) -> GeodeticPoint | None:
    from gcs_planner.scenario import GeodeticPoint

    if not isinstance(value, dict):
        return None
    try:
        return GeodeticPoint.model_validate(value)
    except ValidationError:
        return None


def resolve_geography(data: dict, context: dict) -> dict:
    """The scenario dict with its geography made explicit (see the module docstring)."""
    data = dict(data)
    terrain = data.get("terrain")
    dem = terrain.get("dem") if isinstance(terrain, dict) else None
    dem_path = None
    if isinstance(dem, dict):
        resolved = _resolve_dem(dem, context)
        if resolved is None:
            return data
        data["terrain"] = {**terrain, "dem": resolved}
        dem, dem_path = resolved, resolved["path"]
    elif dem is not None:
        return data

    points = _points(data)
    # an invalid geodetic point stays as it is: the field validation names it
    geo = {(i, f): g for i, f, v in points if (g := _geodetic(v)) is not None}
    local = sum(1 for _, _, v in points if isinstance(v, list | tuple))
    if "origin" not in data:
        origin = _derived_origin(dem_path, list(geo.values()), local)
        if origin is None:
            return data
        data["origin"] = origin
    if not geo and "bounds" in data:
        return data
    frame = _frame(data.get("origin"))
    if frame is None:
        return data
    lonlat = {k: frame.from_lonlat(np.array([g.lon_deg]), np.array([g.lat_deg]))
              for k, g in geo.items()}
    xy = {k: (float(x[0]), float(y[0])) for k, (x, y) in lonlat.items()}
    if "bounds" not in data:
        box = _derived_box(dem_path, frame, data, xy)
        if box is None:
            return data
    else:
        b = data["bounds"]
        try:
            box = (*map(float, b["x_km"]), *map(float, b["y_km"]))
        except (TypeError, ValueError, KeyError):
            return data
    ground = _ground(dem, data, frame, box)
    if ground is None:
        return data
    fleet = [dict(u) if isinstance(u, dict) else u for u in data["fleet"]]
    for (i, f), g in geo.items():
        x, y = xy[(i, f)]
        if g.alt_ref == "amsl":
            z = g.alt_m - frame.alt_amsl_m
        else:
            z = float(ground(np.array([x]), np.array([y]), f"fleet.{i}.{f}")[0]) + g.alt_m
        fleet[i][f] = [x, y, z]
    data["fleet"] = fleet
    if "bounds" not in data:
        data["bounds"] = _derived_bounds(box, ground, fleet)
    return data


def _frame(origin: object) -> LocalFrame | None:
    from gcs_planner.geo.frame import LocalFrame
    from gcs_planner.scenario import Origin

    try:
        o = Origin.model_validate(origin)
    except ValidationError:
        return None
    return LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)


def _derived_origin(dem_path: str | None, geo: list, local: int) -> dict | None:
    if dem_path is not None:
        from gcs_planner.geo.dem import dem_info

        lon, lat = dem_info(dem_path).center_lonlat
        return {"lat_deg": lat, "lon_deg": lon, "alt_amsl_m": 0.0}
    if not geo:
        return None
    if local:
        raise ValueError("origin: required when a start or target is local [x_km, y_km, z_m] "
                         "(local coordinates are distances from it)")
    lat = float(np.mean([g.lat_deg for g in geo]))
    # longitudes as a circular mean: a fleet across the antimeridian
    ang = np.radians([g.lon_deg for g in geo])
    lon = math.degrees(math.atan2(float(np.sin(ang).mean()), float(np.cos(ang).mean())))
    return {"lat_deg": lat, "lon_deg": lon, "alt_amsl_m": 0.0}


def _derived_box(dem_path: str | None, frame: LocalFrame, data: dict, xy: dict
                 ) -> tuple[float, float, float, float] | None:
    if dem_path is not None:
        from gcs_planner.geo.dem import dem_info, local_box_of_dem

        return local_box_of_dem(dem_info(dem_path), frame)
    pts = list(xy.values())
    for _, _, v in _points(data):
        if isinstance(v, list | tuple) and len(v) == 3:
            try:
                pts.append((float(v[0]), float(v[1])))
            except (TypeError, ValueError):
                return None
    if not pts:
        return None
    arr = np.array(pts)
    legs = [math.dist(xy.get((i, "start"), (0, 0)), xy.get((i, "target"), (0, 0)))
            for i in {k[0] for k in xy}]
    pad = max(MIN_PAD_KM, PAD_FRACTION * max(legs or [0.0]))
    return (float(arr[:, 0].min() - pad), float(arr[:, 0].max() + pad),
            float(arr[:, 1].min() - pad), float(arr[:, 1].max() + pad))


def _ground(dem: object, data: dict, frame: LocalFrame, box: tuple[float, float, float, float]
            ) -> Ground | None:
    """A checked terrain sampler (x_km, y_km, where) -> z_m over `box`, or None when
    the terrain is invalid (reported by the field validation)."""
    from gcs_planner.terrain import TerrainCoverageError, TerrainModel

    if isinstance(dem, dict):
        from gcs_planner.geo.dem import DemError, load_dem_terrain

        try:
            surface = load_dem_terrain(dem["path"], frame, box, dem.get("vertical_datum",
                                                                        "egm96"))
        except (DemError, TerrainCoverageError) as exc:
            raise ValueError(str(exc)) from None
    else:
        from gcs_planner.scenario import Terrain

        try:
            surface = TerrainModel.from_terrain(Terrain.model_validate(data.get("terrain")))
        except ValidationError:
            return None

    def ground(x: np.ndarray, y: np.ndarray, where: str) -> np.ndarray:
        try:
            return np.asarray(surface.height(x, y), dtype=np.float64)
        except TerrainCoverageError as exc:
            raise ValueError(f"{where}: {exc}") from None

    ground.surface = surface  # type: ignore[attr-defined]
    return ground


def _derived_bounds(box: tuple[float, float, float, float], ground: Ground, fleet: list) -> dict:
    x_lo, x_hi, y_lo, y_hi = box
    surface = ground.surface
    if getattr(surface, "kind", "") == "dem":
        g_lo, g_hi = surface.min_height_m, surface.max_height_m
    else:
        gx, gy = np.meshgrid(np.linspace(x_lo, x_hi, DERIVED_GRID),
                             np.linspace(y_lo, y_hi, DERIVED_GRID))
        g = surface.height(gx, gy)
        g_lo, g_hi = float(g.min()), float(g.max())
    zs = [float(u[f][2]) for u in fleet if isinstance(u, dict) for f in ("start", "target")
          if isinstance(u.get(f), list | tuple) and len(u[f]) == 3]
    z_lo = math.floor(min([g_lo, *zs]))
    z_hi = math.ceil(max([g_hi, *zs]) + CEILING_M)
    return {"x_km": [x_lo, x_hi], "y_km": [y_lo, y_hi], "z_m": [z_lo, z_hi]}
