"""DEMs written by the tests with rasterio from known surfaces (heights checked exactly)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import rasterio
from affine import Affine
from pyproj import CRS

# A site in Bavaria (UTM zone 32N): the projected-CRS DEMs lie here.
UTM32N = CRS.from_epsg(32632)
SITE_LAT, SITE_LON = 48.10, 11.50


def write_dem(path: Path, crs: CRS, west: float, north: float, cell: float, cols: int,
              rows: int, surface: Callable[[np.ndarray, np.ndarray], np.ndarray],
              dtype: str = "float64", nodata: float | None = -9999.0,
              holes: list[tuple[int, int]] = ()) -> Path:
    """A north-up GeoTIFF whose pixel (col, row) holds surface(x, y) at its centre
    (x, y in the CRS); `holes` (col, row) are nodata."""
    c, r = np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5)
    z = surface(west + c * cell, north - r * cell).astype(dtype)
    for col, row in holes:
        z[row, col] = nodata
    with rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=1, dtype=dtype,
                       crs=crs, transform=Affine(cell, 0.0, west, 0.0, -cell, north),
                       nodata=nodata) as dst:
        dst.write(z, 1)
    return path


def site_utm() -> tuple[float, float]:
    """The site's UTM 32N easting, northing."""
    from pyproj import Transformer

    t = Transformer.from_crs(CRS.from_epsg(4326), UTM32N, always_xy=True)
    return t.transform(SITE_LON, SITE_LAT)


def utm_bilinear(e: np.ndarray, n: np.ndarray) -> np.ndarray:
    """A surface bilinear interpolation reproduces exactly: 400 m + slopes of 1.5 % and
    -1 % + a twist (an E*N term), E, N in m from the site."""
    e0, n0 = site_utm()
    de, dn = e - e0, n - n0
    return 400.0 + 0.015 * de - 0.010 * dn + 2e-7 * de * dn


def lonlat_bilinear(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """As utm_bilinear, in degrees: 300 m + 800 m per degree east, -500 m per degree
    north, + a twist."""
    dl, dp = lon - SITE_LON, lat - SITE_LAT
    return 300.0 + 800.0 * dl - 500.0 * dp + 3000.0 * dl * dp


def dem_scenario(dem_path: str, fleet: list[dict], **extra) -> dict:
    data = {"version": 1, "name": "dem-test", "terrain": {"dem": {"path": dem_path}},
            "fleet": fleet,
            "planner": {"population": 12, "iterations": 40, "waypoints": 6, "seed": 0}}
    data.update(extra)
    return data
