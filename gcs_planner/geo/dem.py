"""DEM terrain: a raster's window around the planning area, sampled bilinearly in
the local frame (docs/model.md, "DEM terrain").

Read once: the window of the raster (any CRS rasterio reads) that covers the bounds
plus `WINDOW_MARGIN_KM`, nodata as NaN. Sampling a local point (x_km, y_km):

1. local -> the raster's pixel coordinates (column, row). Exactly this is
   local -> WGS84 -> the raster's CRS -> the inverse of its geotransform (pyproj);
   over the planning area that map is smooth, so it is fitted once by a polynomial
   in (x, y) (least squares on a 48 x 48 grid of exact transforms, degree raised
   until the largest error on a 4x denser check grid is below `MAP_TOLERANCE_PX`).
   The hot loop then pays one small matrix product, not a projection per point.
   Points outside the fitted area (a flown track past the bounds) are transformed
   exactly.
2. bilinear interpolation between the four pixel centres around it (pixel values
   are taken at pixel centres); within the outer half pixel of the raster the edge
   values extend (the raster's extent is its coverage).

A point outside the raster, outside the window read, or on a nodata cell is a
`TerrainCoverageError` naming the point in local and geodetic coordinates; a
scenario's bounds must lie on valid data (checked when the DEM is loaded), so the
optimizer's candidates never leave it.

Heights are AMSL (above the geoid: EGM96 or EGM2008, as SRTM, Copernicus GLO-30
and most national DEMs are, and as MAVLink's AMSL altitudes are); local z_m =
height - origin.alt_amsl_m. A DEM whose heights are above the WGS84 ellipsoid must
be converted to geoid heights first: `vertical_datum: "ellipsoid"` is refused.

Over 400 lines on purpose: reading the window, the fitted pixel map and the bilinear
sampler share the raster's window and its geotransform; one reader, one module.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rasterio
import rasterio.errors
import rasterio.windows
from pyproj import CRS

from gcs_planner.geo.frame import WGS84, LocalFrame
from gcs_planner.terrain import TerrainCoverageError

# Margin of the window read (and of the fitted map) around the bounds: a flown track
# runs a little past them (turns, loiters) and is still sampled on data.
WINDOW_MARGIN_KM = 2.0
# Largest error of the fitted local -> pixel map, in pixels (1e-4 of a 90 m cell is
# 9 mm horizontally: far below any DEM's accuracy).
MAP_TOLERANCE_PX = 1e-4
MAP_FIT_GRID = 48
MAP_MAX_DEGREE = 7
# Largest window read: 64 M cells (512 MB as float64) is beyond any planning area's need.
MAX_WINDOW_CELLS = 64_000_000
# Eq. (10) on a DEM: theta is the local terrain slope, floored (a plain's contour at
# the flying height would be infinitely far): tan(1.15 deg).
TAN_THETA_MIN = 0.02


class DemError(ValueError):
    """A DEM file that cannot be used (unreadable, no CRS, too small, ...)."""


@dataclass(frozen=True)
class DemInfo:
    """What a raster is, from its header (no cells read)."""

    path: str
    crs_wkt: str
    width: int
    height: int
    transform: tuple[float, ...]  # the affine geotransform a, b, c, d, e, f
    nodata: float | None
    dtype: str
    lon_range: tuple[float, float]  # the extent in WGS84 (for messages, the origin)
    lat_range: tuple[float, float]

    @property
    def center_lonlat(self) -> tuple[float, float]:
        return 0.5 * sum(self.lon_range), 0.5 * sum(self.lat_range)

    def describe(self) -> str:
        lon, lat = self.lon_range, self.lat_range
        return (f"{Path(self.path).name} (extent lon {lon[0]:.5f}..{lon[1]:.5f}"
                f", lat {lat[0]:.5f}..{lat[1]:.5f})")


def _pixel_to_crs(transform: tuple[float, ...], col: np.ndarray, row: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (col, row; (0, 0) the upper-left pixel's centre) -> CRS x, y."""
    a, b, c, d, e, f = transform[:6]
    u, v = col + 0.5, row + 0.5
    return a * u + b * v + c, d * u + e * v + f


def _crs_to_pixel(transform: tuple[float, ...], x: np.ndarray, y: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    a, b, c, d, e, f = transform[:6]
    det = a * e - b * d
    dx, dy = x - c, y - f
    return (e * dx - b * dy) / det - 0.5, (-d * dx + a * dy) / det - 0.5


@functools.lru_cache(maxsize=16)
def _read_info(path: str, mtime_ns: int, size: int) -> DemInfo:
    try:
        with rasterio.open(path) as src:
            if src.count < 1:
                raise DemError(f"{path}: no raster band")
            if src.crs is None:
                raise DemError(f"{path}: the raster has no CRS (a GeoTIFF needs its "
                               "georeferencing)")
            if src.width < 2 or src.height < 2:
                raise DemError(f"{path}: {src.width} x {src.height} cells; a DEM needs >= 2 x 2")
            t = tuple(src.transform)[:6]
            crs = CRS.from_wkt(src.crs.to_wkt())
            info_nodata = src.nodata
            dtype = src.dtypes[0]
            width, height = src.width, src.height
    except rasterio.errors.RasterioIOError as exc:
        raise DemError(f"{path}: not a raster rasterio can read: {exc}") from None
    if np.dtype(dtype).kind not in "iuf":
        raise DemError(f"{path}: band 1 is {dtype}; heights must be numbers")
    # The extent in WGS84: the raster's outline, densely sampled, transformed.
    s = np.linspace(0.0, 1.0, 65)
    along_w, along_h = s * width - 0.5, s * height - 0.5
    cols = np.concatenate([np.full_like(s, -0.5), along_w, np.full_like(s, width - 0.5),
                           along_w])
    rows = np.concatenate([along_h, np.full_like(s, -0.5), along_h,
                           np.full_like(s, height - 0.5)])
    x, y = _pixel_to_crs(t, cols, rows)
    from gcs_planner.geo.frame import _transformer

    lon, lat = _transformer(crs.to_wkt(), WGS84.to_wkt()).transform(x, y)
    lon, lat = np.asarray(lon), np.asarray(lat)
    if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
        raise DemError(f"{path}: its extent does not transform to WGS84 latitude/longitude")
    return DemInfo(path=path, crs_wkt=crs.to_wkt(), width=width, height=height, transform=t,
                   nodata=None if info_nodata is None else float(info_nodata), dtype=str(dtype),
                   lon_range=(float(lon.min()), float(lon.max())),
                   lat_range=(float(lat.min()), float(lat.max())))


def _stat(path: str) -> tuple[int, int]:
    try:
        st = os.stat(path)
    except OSError as exc:
        raise DemError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return st.st_mtime_ns, st.st_size


def dem_info(path: str | Path) -> DemInfo:
    """The header of the DEM at `path` (cached while the file is unchanged)."""
    p = str(Path(path).resolve())
    return _read_info(p, *_stat(p))


def _poly_features(u: np.ndarray, v: np.ndarray, degree: int) -> np.ndarray:
    """Monomials u^i v^j, i + j <= degree: (T, n) for u, v (n,)."""
    rows = [u ** i * v ** (d - i) for d in range(degree + 1) for i in range(d, -1, -1)]
    return np.stack(rows)


@dataclass(frozen=True)
class PixelMap:
    """local (x_m, y_m) -> window pixel (col, row) as a polynomial in normalised
    u = (x - cx) / scale, v = (y - cy) / scale over the box [x_lo, x_hi] x [y_lo, y_hi]."""

    degree: int
    coef: np.ndarray  # (2, T)
    cx_m: float
    cy_m: float
    inv_scale: float
    box_m: tuple[float, float, float, float]  # x_lo, x_hi, y_lo, y_hi
    max_error_px: float

    def __call__(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """(2, n): col, row of points x_m, y_m (n,)."""
        if self.degree != 3:
            u = (x_m - self.cx_m) * self.inv_scale
            v = (y_m - self.cy_m) * self.inv_scale
            return self.coef @ _poly_features(u, v, self.degree)
        # the usual case, the monomials written into one buffer (hot loop)
        f = np.empty((10, x_m.shape[0]))
        f[0] = 1.0
        u, v, uu, uv, vv = f[1], f[2], f[3], f[4], f[5]
        np.subtract(x_m, self.cx_m, out=u)
        u *= self.inv_scale
        np.subtract(y_m, self.cy_m, out=v)
        v *= self.inv_scale
        np.multiply(u, u, out=uu)
        np.multiply(u, v, out=uv)
        np.multiply(v, v, out=vv)
        np.multiply(uu, u, out=f[6])
        np.multiply(uu, v, out=f[7])
        np.multiply(uv, v, out=f[8])
        np.multiply(vv, v, out=f[9])
        return self.coef @ f

    def inside(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        x_lo, x_hi, y_lo, y_hi = self.box_m
        return (x_m >= x_lo) & (x_m <= x_hi) & (y_m >= y_lo) & (y_m <= y_hi)


def _fit_pixel_map(exact: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
                   box_m: tuple[float, float, float, float]) -> PixelMap:
    """Fit `exact(x_m, y_m) -> (col, row)` on box_m (see the module docstring)."""
    x_lo, x_hi, y_lo, y_hi = box_m
    cx, cy = 0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)
    scale = max(0.5 * (x_hi - x_lo), 0.5 * (y_hi - y_lo), 1.0)

    def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
        gx, gy = np.meshgrid(np.linspace(x_lo, x_hi, n), np.linspace(y_lo, y_hi, n))
        return gx.reshape(-1), gy.reshape(-1)

    fx, fy = grid(MAP_FIT_GRID)
    target = np.stack(exact(fx, fy))
    cx_, cy_ = grid(4 * MAP_FIT_GRID - 1)
    check = np.stack(exact(cx_, cy_))
    best: PixelMap | None = None
    for degree in range(3, MAP_MAX_DEGREE + 1):
        feats = _poly_features((fx - cx) / scale, (fy - cy) / scale, degree)
        coef, *_ = np.linalg.lstsq(feats.T, target.T, rcond=None)
        pm = PixelMap(degree, np.ascontiguousarray(coef.T), cx, cy, 1.0 / scale, box_m, 0.0)
        err = float(np.abs(pm(cx_, cy_) - check).max())
        pm = PixelMap(degree, pm.coef, cx, cy, 1.0 / scale, box_m, err)
        if best is None or err < best.max_error_px:
            best = pm
        if err <= MAP_TOLERANCE_PX:
            break
    assert best is not None
    best.coef.setflags(write=False)
    return best


@dataclass(frozen=True)
class DemTerrain:
    """A DEM window in the local frame: the terrain interface of `gcs_planner.terrain`.

    cells (5, (rows - 1) * (cols - 1)): per cell between pixel centres (col, row) ..
    (col + 1, row + 1), flat index row * (cols - 1) + col, the bilinear coefficients
    h00, h10 - h00, h01 - h00, h11 - h10 - h01 + h00 in local z_m (h10: one column
    right), and 0.001 / tan(theta) with theta the cell's slope (docs/model.md).
    """

    info: DemInfo
    frame: LocalFrame
    vertical_datum: str
    col_off: int
    row_off: int
    cols: int
    rows: int
    cells: np.ndarray
    pixel_map: PixelMap
    min_height_m: float  # over the window's data, local z_m
    max_height_m: float

    kind = "dem"

    def __post_init__(self) -> None:
        # Pixel coordinates are clamped onto [0, n - 1) (the edge values extend over
        # the outer half pixel; the largest float below n - 1 keeps the cell index at
        # n - 2 without a second clamp).
        hi = np.array([[np.nextafter(self.cols - 1.0, 0.0)], [np.nextafter(self.rows - 1.0, 0.0)]])
        object.__setattr__(self, "_clamp_lo", np.zeros((2, 1)))
        object.__setattr__(self, "_clamp_hi", hi)

    # -- the hot loop: points inside the bounds, no checks ----------------------------
    def _cell_terms(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points x_m, y_m (n,) -> (the coefficients of their cells (5, n), the
        fractions (2, n) within them)."""
        c = self.pixel_map(x_m, y_m)
        np.clip(c, self._clamp_lo, self._clamp_hi, out=c)
        i = c.astype(np.intp)  # floor: c >= 0
        c -= i
        idx = i[1]
        idx *= self.cols - 1
        idx += i[0]
        return self.cells.take(idx, axis=1), c

    @staticmethod
    def _bilinear_of(k: np.ndarray, f: np.ndarray) -> np.ndarray:
        """h00 + fx (b + fy d) + fy c for cell terms k (5, n), fractions f (2, n)."""
        h = np.multiply(f[1], k[3])
        h += k[1]
        h *= f[0]
        h += k[0]
        t = np.multiply(f[1], k[2], out=k[2])
        h += t
        return h

    def height_of_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Terrain z_m at x_m, y_m (same shape, in m), inside the bounds."""
        shape = np.shape(x_m)
        k, f = self._cell_terms(np.reshape(x_m, -1), np.reshape(y_m, -1))
        return self._bilinear_of(k, f).reshape(shape)

    def height_of_xy_m(self, xy_m: np.ndarray) -> np.ndarray:
        """`height_of_m` at points xy_m (2, ...) in m: (...)."""
        return self.height_of_m(xy_m[0], xy_m[1])

    def height_and_slope_m(self, x_m: np.ndarray, y_m: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
        """(terrain z_m, 0.001 / tan(theta) in km per m of depth) at x_m, y_m (n,) in
        m, inside the bounds."""
        k, f = self._cell_terms(x_m, y_m)
        return self._bilinear_of(k, f), k[4]

    # -- checked: any point; outside the data is an error naming it -------------------
    def height(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
        """Terrain z_m at x_km, y_km (broadcastable shapes); TerrainCoverageError
        naming the first point without data."""
        xk, yk = np.broadcast_arrays(np.asarray(x_km, dtype=np.float64),
                                     np.asarray(y_km, dtype=np.float64))
        shape = xk.shape
        x_m = xk.reshape(-1) * 1000.0
        y_m = yk.reshape(-1) * 1000.0
        if not (np.isfinite(x_m).all() and np.isfinite(y_m).all()):
            raise TerrainCoverageError("terrain: a point with NaN or infinite coordinates")
        c = np.empty((2, x_m.size))
        inside = self.pixel_map.inside(x_m, y_m)
        c[:, inside] = self.pixel_map(x_m[inside], y_m[inside])
        if not inside.all():
            c[:, ~inside] = np.stack(self._local_to_pixel(x_m[~inside], y_m[~inside]))
        full_c, full_r = c[0] + self.col_off, c[1] + self.row_off
        off_raster = ((full_c < -0.5) | (full_c > self.info.width - 0.5)
                      | (full_r < -0.5) | (full_r > self.info.height - 0.5))
        if off_raster.any():
            k = int(np.argmax(off_raster))
            raise TerrainCoverageError(
                f"terrain: {self._where(x_m[k], y_m[k])} is outside the DEM "
                f"{self.info.describe()}")
        off_window = ((c[0] < -0.5) | (c[0] > self.cols - 0.5)
                      | (c[1] < -0.5) | (c[1] > self.rows - 0.5))
        if off_window.any():
            k = int(np.argmax(off_window))
            raise TerrainCoverageError(
                f"terrain: {self._where(x_m[k], y_m[k])} is more than {WINDOW_MARGIN_KM:g} km "
                f"outside the bounds, beyond the part of {self.info.describe()} read")
        np.clip(c, self._clamp_lo, self._clamp_hi, out=c)
        i = c.astype(np.intp)
        c -= i
        h = self._bilinear_of(self.cells.take(i[1] * (self.cols - 1) + i[0], axis=1), c)
        bad = np.isnan(h)
        if bad.any():
            k = int(np.argmax(bad))
            raise TerrainCoverageError(
                f"terrain: no data (nodata) in the DEM {Path(self.info.path).name} at "
                f"{self._where(x_m[k], y_m[k])}")
        return h.reshape(shape)

    def _local_to_pixel(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact local -> window pixel coordinates."""
        crs = CRS.from_wkt(self.info.crs_wkt)
        ex, ey = self.frame.transformer_to(crs).transform(x_m, y_m)
        col, row = _crs_to_pixel(self.info.transform, np.asarray(ex), np.asarray(ey))
        return col - self.col_off, row - self.row_off

    def _where(self, x_m: float, y_m: float) -> str:
        lon, lat = self.frame.to_lonlat(np.array([x_m / 1000.0]), np.array([y_m / 1000.0]))
        return (f"x {x_m / 1000.0:.3f} km, y {y_m / 1000.0:.3f} km "
                f"(lat {float(lat[0]):.6f}, lon {float(lon[0]):.6f})")

    def describe(self) -> dict:
        """What plan.json says of this terrain."""
        return {
            "kind": "dem", "file": Path(self.info.path).name, "crs": CRS.from_wkt(
                self.info.crs_wkt).to_string(),
            "cells": [self.info.width, self.info.height],
            "window": {"col_off": self.col_off, "row_off": self.row_off,
                       "cols": self.cols, "rows": self.rows},
            "vertical_datum": self.vertical_datum, "heights": "AMSL (above the geoid)",
            "interpolation": "bilinear between pixel centres",
            "map_degree": self.pixel_map.degree,
            "map_max_error_px": self.pixel_map.max_error_px,
            "min_height_amsl_m": self.min_height_m + self.frame.alt_amsl_m,
            "max_height_amsl_m": self.max_height_m + self.frame.alt_amsl_m,
        }


def local_box_of_dem(info: DemInfo, frame: LocalFrame) -> tuple[float, float, float, float]:
    """The largest axis-aligned local box (km: x_lo, x_hi, y_lo, y_hi) inside the
    raster's extent, by sampling its four edges (exact for a rectangle in any CRS whose
    image is convex-ish, as over any planning area)."""
    s = np.linspace(0.0, 1.0, 257)
    w, h = info.width, info.height
    along_w, along_h = s * w - 0.5, s * h - 0.5
    edges = {  # pixel coordinates along each edge of the extent
        "left": (np.full_like(s, -0.5), along_h),
        "right": (np.full_like(s, w - 0.5), along_h),
        "top": (along_w, np.full_like(s, -0.5)),
        "bottom": (along_w, np.full_like(s, h - 0.5)),
    }
    crs = CRS.from_wkt(info.crs_wkt)
    tr = frame.transformer_from(crs)
    local = {}
    for name, (c, r) in edges.items():
        x, y = _pixel_to_crs(info.transform, c, r)
        lx, ly = tr.transform(x, y)
        local[name] = (np.asarray(lx) / 1000.0, np.asarray(ly) / 1000.0)
    xs = [local[n][0] for n in local]
    ys = [local[n][1] for n in local]
    # Which edges face west/east/south/north in the local frame (a raster may be
    # stored upside down or rotated): by their mean position.
    by_x = sorted(range(4), key=lambda i: xs[i].mean())
    by_y = sorted(range(4), key=lambda i: ys[i].mean())
    x_lo, x_hi = xs[by_x[0]].max(), xs[by_x[-1]].min()
    y_lo, y_hi = ys[by_y[0]].max(), ys[by_y[-1]].min()
    # a millimetre inside, so the box's corners are on data after rounding
    return float(x_lo) + 1e-6, float(x_hi) - 1e-6, float(y_lo) + 1e-6, float(y_hi) - 1e-6


@functools.lru_cache(maxsize=2)
def _load(path: str, mtime_ns: int, size: int, frame: LocalFrame,
          box_km: tuple[float, float, float, float], vertical_datum: str) -> DemTerrain:
    info = _read_info(path, mtime_ns, size)
    crs = CRS.from_wkt(info.crs_wkt)
    x_lo, x_hi, y_lo, y_hi = box_km
    m = WINDOW_MARGIN_KM
    fit_box_m = ((x_lo - m) * 1000.0, (x_hi + m) * 1000.0, (y_lo - m) * 1000.0,
                 (y_hi + m) * 1000.0)
    to_crs = frame.transformer_to(crs)

    def exact_full(x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ex, ey = to_crs.transform(x_m, y_m)
        return _crs_to_pixel(info.transform, np.asarray(ex), np.asarray(ey))

    # The window: the pixel box of the fitted area's outline, clipped to the raster.
    s = np.linspace(0.0, 1.0, 129)
    bx0, bx1, by0, by1 = fit_box_m
    ox = np.concatenate([bx0 + s * (bx1 - bx0), np.full_like(s, bx1), bx1 - s * (bx1 - bx0),
                         np.full_like(s, bx0)])
    oy = np.concatenate([np.full_like(s, by0), by0 + s * (by1 - by0), np.full_like(s, by1),
                         by1 - s * (by1 - by0)])
    oc, orow = exact_full(ox, oy)
    if not (np.isfinite(oc).all() and np.isfinite(orow).all()):
        raise DemError(f"{path}: the planning area does not transform into the DEM's CRS")
    c0 = max(0, int(math.floor(oc.min())) - 1)
    c1 = min(info.width, int(math.ceil(oc.max())) + 2)
    r0 = max(0, int(math.floor(orow.min())) - 1)
    r1 = min(info.height, int(math.ceil(orow.max())) + 2)
    if c1 - c0 < 2 or r1 - r0 < 2:
        raise TerrainCoverageError(f"terrain: the bounds lie outside the DEM {info.describe()}")
    if (c1 - c0) * (r1 - r0) > MAX_WINDOW_CELLS:
        raise DemError(f"{path}: the bounds cover {(c1 - c0) * (r1 - r0)} cells of the DEM; "
                       f"at most {MAX_WINDOW_CELLS} are read (use a coarser DEM)")
    window = rasterio.windows.Window(c0, r0, c1 - c0, r1 - r0)
    try:
        with rasterio.open(path) as src:
            raw = src.read(1, window=window, masked=True)
    except rasterio.errors.RasterioIOError as exc:
        raise DemError(f"{path}: cannot read the DEM's cells: {exc}") from None
    data = np.asarray(raw.filled(np.nan) if raw.dtype.kind == "f" else
                      raw.astype(np.float64).filled(np.nan), dtype=np.float64)
    data[~np.isfinite(data)] = np.nan
    data -= frame.alt_amsl_m
    rows, cols = data.shape

    def exact_window(x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, r = exact_full(x_m, y_m)
        return c - c0, r - r0

    pixel_map = _fit_pixel_map(exact_window, fit_box_m)
    # Bilinear coefficients per cell, and its slope: the gradient at the cell's centre
    # (d/dcol = b + d/2, d/drow = c + d/2) through the map's Jacobian at the area's
    # centre, d(col, row)/d(x_m, y_m) (the map's linear terms).
    h00, h10 = data[:-1, :-1], data[:-1, 1:]
    h01, h11 = data[1:, :-1], data[1:, 1:]
    b, c, d = h10 - h00, h01 - h00, h11 - h10 - h01 + h00
    jac = pixel_map.coef[:, 1:3] * pixel_map.inv_scale  # (2, 2): rows col, row; cols x, y
    gc, gr = b + 0.5 * d, c + 0.5 * d
    gx = gc * jac[0, 0] + gr * jac[1, 0]
    gy = gc * jac[0, 1] + gr * jac[1, 1]
    slope = np.maximum(np.hypot(gx, gy), TAN_THETA_MIN)
    cells = np.stack([h00, b, c, d, 0.001 / slope]).reshape(5, -1)
    cells.setflags(write=False)
    valid = np.isfinite(data)
    if not valid.any():
        raise TerrainCoverageError(f"terrain: the DEM {info.describe()} has no data under "
                                   "the bounds")
    terrain = DemTerrain(
        info=info, frame=frame, vertical_datum=vertical_datum, col_off=c0, row_off=r0,
        cols=cols, rows=rows, cells=cells, pixel_map=pixel_map,
        min_height_m=float(np.nanmin(data)), max_height_m=float(np.nanmax(data)))
    _check_bounds_on_data(terrain, data, box_km)
    return terrain


def _check_bounds_on_data(terrain: DemTerrain, data: np.ndarray,
                          box_km: tuple[float, float, float, float]) -> None:
    """The bounds' outline on the raster, and no nodata cell the bounds' samples use."""
    x_lo, x_hi, y_lo, y_hi = box_km
    s = np.linspace(0.0, 1.0, 65)
    ox = np.concatenate([x_lo + s * (x_hi - x_lo), np.full_like(s, x_hi),
                         x_hi - s * (x_hi - x_lo), np.full_like(s, x_lo)])
    oy = np.concatenate([np.full_like(s, y_lo), y_lo + s * (y_hi - y_lo), np.full_like(s, y_hi),
                         y_hi - s * (y_hi - y_lo)])
    try:
        terrain.height(ox, oy)  # the outline: on the raster (raises naming where)
    except TerrainCoverageError as exc:
        raise TerrainCoverageError(
            f"{exc} (bounds x_km [{x_lo:g}, {x_hi:g}], y_km [{y_lo:g}, {y_hi:g}] must lie on "
            "the DEM)") from None
    holes = np.argwhere(np.isnan(data))
    if holes.size == 0:
        return
    # A nodata pixel matters when some point of the bounds is within a pixel of it:
    # map the holes' centres to local and test against the bounds grown by a pixel.
    crs = CRS.from_wkt(terrain.info.crs_wkt)
    ex, ey = _pixel_to_crs(terrain.info.transform, holes[:, 1] + terrain.col_off + 0.0,
                           holes[:, 0] + terrain.row_off + 0.0)
    lx, ly = terrain.frame.transformer_from(crs).transform(ex, ey)
    lx, ly = np.asarray(lx) / 1000.0, np.asarray(ly) / 1000.0
    jac = terrain.pixel_map.coef[:, 1:3] * terrain.pixel_map.inv_scale
    pixel_km = 1.5 / max(float(np.abs(jac).max()), 1e-12) / 1000.0
    near = ((lx >= x_lo - pixel_km) & (lx <= x_hi + pixel_km)
            & (ly >= y_lo - pixel_km) & (ly <= y_hi + pixel_km))
    if near.any():
        k = int(np.argmax(near))
        raise TerrainCoverageError(
            f"terrain: the DEM {Path(terrain.info.path).name} has no data (nodata) at "
            f"{terrain._where(lx[k] * 1000.0, ly[k] * 1000.0)}, inside the bounds "
            f"({int(near.sum())} nodata cells there): choose bounds on data")


def load_dem_terrain(path: str | Path, frame: LocalFrame,
                     box_km: tuple[float, float, float, float],
                     vertical_datum: str = "egm96") -> DemTerrain:
    """The DEM at `path` as terrain in `frame` over the local box (x_lo, x_hi, y_lo,
    y_hi km), its window read once (cached while the file, frame and box are unchanged)."""
    if vertical_datum not in ("egm96", "egm2008"):
        raise DemError(f"vertical_datum {vertical_datum!r}: heights must be above the geoid "
                       "(egm96 or egm2008), as MAVLink's AMSL altitudes are; convert an "
                       "ellipsoidal DEM to geoid heights first")
    p = str(Path(path).resolve())
    return _load(p, *_stat(p), frame, tuple(float(v) for v in box_km), vertical_datum)
