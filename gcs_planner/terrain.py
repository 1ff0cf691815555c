"""Terrain of the planning space: the one interface every part of the code samples.

`terrain_for(scenario)` gives the scenario's terrain: the paper's analytic surface,
eq. (1)-(3) (`TerrainModel`), or a DEM (`gcs_planner.geo.dem.DemTerrain`, bilinear
between pixel centres, docs/model.md "DEM terrain"). Both offer
`height(x_km, y_km) -> z_m` (local coordinates, any broadcastable shapes; a DEM raises
`TerrainCoverageError` naming a point it has no data for) and `describe()`; the hot
loop's samplers and the threat term's field come from `encoding.hot_terrain` and
`costs.threat.threat_field_for`.

x and y are in km (the paper evaluates eq. (1) with km coordinates), heights in m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:  # scenario validation uses this module: no import cycle at run time
    from gcs_planner.scenario import Scenario, Terrain


class TerrainCoverageError(ValueError):
    """A point where the terrain has no height (outside a DEM's extent, or nodata);
    the message names the point."""


class TerrainSurface(Protocol):
    """What the code asks of a terrain (TerrainModel, DemTerrain)."""

    kind: str

    def height(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray: ...

    def describe(self) -> dict: ...


@dataclass(frozen=True)
class TerrainModel:
    """Vectorised terrain: base surface eq. (1), peaks eq. (2), their maximum eq. (3).

    Peak arrays have shape (K,): heights `h_m`, centres `x0_km`, `y0_km`,
    slopes `xs_km`, `ys_km`.
    """

    a: float
    b: float
    c: float
    d: float
    e: float
    f: float
    g: float
    h_m: np.ndarray
    x0_km: np.ndarray
    y0_km: np.ndarray
    xs_km: np.ndarray
    ys_km: np.ndarray

    kind = "analytic"

    @classmethod
    def from_terrain(cls, terrain: Terrain) -> TerrainModel:
        base = terrain.base
        peaks = terrain.peaks

        def column(values: list[float]) -> np.ndarray:
            out = np.asarray(values, dtype=np.float64).reshape(-1)
            out.setflags(write=False)
            return out

        return cls(
            a=base.a, b=base.b, c=base.c, d=base.d, e=base.e, f=base.f, g=base.g,
            h_m=column([p.height_m for p in peaks]),
            x0_km=column([p.center_km[0] for p in peaks]),
            y0_km=column([p.center_km[1] for p in peaks]),
            xs_km=column([p.slope_km[0] for p in peaks]),
            ys_km=column([p.slope_km[1] for p in peaks]),
        )

    def base_height(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
        """Eq. (1): z1(x, y) in m; any broadcastable shapes."""
        x = np.asarray(x_km, dtype=np.float64)
        y = np.asarray(y_km, dtype=np.float64)
        r = np.sqrt(x * x + y * y)
        return (
            np.sin(y + self.a)
            + self.b * np.sin(x)
            + self.c * np.cos(self.d * r)
            + self.e * np.cos(y)
            + self.f * np.sin(self.f * r)
            + self.g * np.cos(y)
        )

    def peak_height(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
        """Eq. (2): z2(x, y) in m, the sum of the Gaussian peaks; any broadcastable shapes."""
        x = np.asarray(x_km, dtype=np.float64)[..., None]
        y = np.asarray(y_km, dtype=np.float64)[..., None]
        u = (x - self.x0_km) / self.xs_km
        v = (y - self.y0_km) / self.ys_km
        return np.sum(self.h_m * np.exp(-(u * u) - v * v), axis=-1)

    def height(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
        """Eq. (3): z = max(z1, z2) in m; any broadcastable shapes."""
        return np.maximum(self.base_height(x_km, y_km), self.peak_height(x_km, y_km))


    def describe(self) -> dict:
        """What plan.json says of this terrain."""
        return {"kind": "analytic", "model": "eq. (1)-(3)", "peaks": int(self.h_m.shape[0])}


def terrain_for(scenario: Scenario) -> TerrainSurface:
    """The scenario's terrain (a DEM's window is read once and cached while the file,
    origin and bounds are unchanged)."""
    spec = scenario.terrain
    dem = getattr(spec, "dem", None)
    if dem is None:
        return TerrainModel.from_terrain(spec)
    from gcs_planner.geo.dem import load_dem_terrain  # rasterio only where a DEM is used
    from gcs_planner.geo.frame import LocalFrame

    o, b = scenario.origin, scenario.bounds
    return load_dem_terrain(dem.path, LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m),
                            (*b.x_km, *b.y_km), dem.vertical_datum)


def terrain_height(terrain: Terrain, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
    """Terrain height in m (eq. 3) at the given local coordinates in km."""
    return TerrainModel.from_terrain(terrain).height(x_km, y_km)
