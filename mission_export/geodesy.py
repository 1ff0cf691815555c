"""Local scenario coordinates <-> WGS84, by the scenario file's convention (README,
docs/model.md "Geodetic scenarios").

A local point `[x_km, y_km, z_m]` lies at ground (geodesic) distance `hypot(x, y)` km
from the origin at azimuth `atan2(x, y)` from north: the azimuthal equidistant
projection centred on the origin, on the WGS84 ellipsoid (not a sphere, not a tangent
plane). Heights are not projected: altitude AMSL = `origin.alt_amsl_m + z_m`.

GeographicLib (Karney's geodesic algorithms, accurate to nanometres) solves the direct
and inverse problems, so the mapping is exact to well under a millimetre at any range
the scenario schema allows (2000 km).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from geographiclib.geodesic import Geodesic

_WGS84 = Geodesic.WGS84
_DIRECT_MASK = Geodesic.LATITUDE | Geodesic.LONGITUDE
_INVERSE_MASK = Geodesic.DISTANCE | Geodesic.AZIMUTH


class GeodeticOrigin(Protocol):
    """What the projection needs of an origin (`gcs_planner.scenario.Origin` fits)."""

    @property
    def lat_deg(self) -> float: ...

    @property
    def lon_deg(self) -> float: ...

    @property
    def alt_amsl_m(self) -> float: ...


def _as_points(points_km: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    pts = np.asarray(points_km, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts.reshape(1, -1)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_km must have shape (M, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points_km holds NaN or infinite values")
    return pts


def local_to_geodetic(
    origin: GeodeticOrigin, points_km: np.ndarray | Sequence[Sequence[float]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local `[x_km east, y_km north, z_m]` -> WGS84.

    points_km: (M, 3) (a single (3,) point is taken as M = 1).
    Returns (lat_deg (M,), lon_deg (M,), alt_amsl_m (M,)); longitudes in [-180, 180).
    """
    pts = _as_points(points_km)
    m = pts.shape[0]
    lat = np.empty(m)
    lon = np.empty(m)
    lat0, lon0 = float(origin.lat_deg), float(origin.lon_deg)
    for i in range(m):
        x_m = pts[i, 0] * 1000.0
        y_m = pts[i, 1] * 1000.0
        s_m = math.hypot(x_m, y_m)
        if s_m == 0.0:
            lat[i], lon[i] = lat0, lon0
            continue
        azi_deg = math.degrees(math.atan2(x_m, y_m))
        g = _WGS84.Direct(lat0, lon0, azi_deg, s_m, _DIRECT_MASK)
        lat[i], lon[i] = g["lat2"], g["lon2"]
    wrap = (lon < -180.0) | (lon >= 180.0)  # only where needed: the modulo costs ulps
    lon[wrap] = (lon[wrap] + 180.0) % 360.0 - 180.0
    alt = float(origin.alt_amsl_m) + pts[:, 2]
    return lat, lon, alt


def geodetic_to_local(
    origin: GeodeticOrigin,
    lat_deg: np.ndarray | Sequence[float] | float,
    lon_deg: np.ndarray | Sequence[float] | float,
    alt_amsl_m: np.ndarray | Sequence[float] | float,
) -> np.ndarray:
    """WGS84 -> local `[x_km, y_km, z_m]`, the inverse of `local_to_geodetic`.

    lat_deg, lon_deg, alt_amsl_m: (M,) each (scalars broadcast).
    Returns points_km: (M, 3).
    """
    lat, lon, alt = np.broadcast_arrays(
        np.atleast_1d(np.asarray(lat_deg, dtype=np.float64)),
        np.atleast_1d(np.asarray(lon_deg, dtype=np.float64)),
        np.atleast_1d(np.asarray(alt_amsl_m, dtype=np.float64)),
    )
    if lat.ndim != 1:
        raise ValueError(f"lat/lon/alt must be 1-D, got shape {lat.shape}")
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon)) and np.all(np.isfinite(alt))):
        raise ValueError("lat/lon/alt hold NaN or infinite values")
    if np.any(np.abs(lat) > 90.0):
        raise ValueError(f"latitude outside [-90, 90]: {lat[np.abs(lat) > 90.0][0]}")
    lat0, lon0 = float(origin.lat_deg), float(origin.lon_deg)
    out = np.empty((lat.shape[0], 3))
    for i in range(lat.shape[0]):
        if lat[i] == lat0 and lon[i] == lon0:
            out[i, 0] = out[i, 1] = 0.0
            continue
        g = _WGS84.Inverse(lat0, lon0, float(lat[i]), float(lon[i]), _INVERSE_MASK)
        azi = math.radians(g["azi1"])
        s_km = g["s12"] / 1000.0
        out[i, 0] = s_km * math.sin(azi)
        out[i, 1] = s_km * math.cos(azi)
    out[:, 2] = alt - float(origin.alt_amsl_m)
    return out
