"""The scenario's local frame on WGS84, vectorised with pyproj (PROJ).

A local point `[x_km, y_km, z_m]` lies at geodesic distance hypot(x, y) km from the
origin at azimuth atan2(x, y): PROJ's ellipsoidal azimuthal equidistant projection
(`+proj=aeqd +ellps=WGS84`), which solves the geodesic problems with Karney's
algorithms, the same as `mission_export/geodesy.py` (GeographicLib); the two agree to
micrometres (tests/gcs_planner/test_geo_frame.py). Heights are not projected:
altitude AMSL = `origin.alt_amsl_m + z_m`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pyproj import CRS, Transformer

WGS84 = CRS.from_epsg(4326)


@functools.lru_cache(maxsize=64)
def _transformer(src_wkt: str, dst_wkt: str) -> Transformer:
    return Transformer.from_crs(CRS.from_wkt(src_wkt), CRS.from_wkt(dst_wkt), always_xy=True)


@dataclass(frozen=True)
class LocalFrame:
    """The azimuthal equidistant frame centred on (lat0_deg, lon0_deg); x east, y north."""

    lat0_deg: float
    lon0_deg: float
    alt_amsl_m: float = 0.0

    @property
    def crs(self) -> CRS:
        return CRS.from_proj4(f"+proj=aeqd +lat_0={self.lat0_deg!r} +lon_0={self.lon0_deg!r} "
                              "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs")

    def transformer_to(self, crs: CRS) -> Transformer:
        """local (x_m, y_m) -> `crs` (always x = easting / longitude first)."""
        return _transformer(self.crs.to_wkt(), crs.to_wkt())

    def transformer_from(self, crs: CRS) -> Transformer:
        """`crs` (x first) -> local (x_m, y_m)."""
        return _transformer(crs.to_wkt(), self.crs.to_wkt())

    def to_lonlat(self, x_km: np.ndarray, y_km: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local x_km, y_km (same shape) -> (lon_deg, lat_deg) of that shape."""
        x = np.asarray(x_km, dtype=np.float64) * 1000.0
        y = np.asarray(y_km, dtype=np.float64) * 1000.0
        lon, lat = self.transformer_to(WGS84).transform(x, y)
        return np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)

    def from_lonlat(self, lon_deg: np.ndarray, lat_deg: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """(lon_deg, lat_deg) (same shape) -> local (x_km, y_km) of that shape."""
        x, y = self.transformer_from(WGS84).transform(
            np.asarray(lon_deg, dtype=np.float64), np.asarray(lat_deg, dtype=np.float64))
        return np.asarray(x, dtype=np.float64) / 1000.0, np.asarray(y, dtype=np.float64) / 1000.0
