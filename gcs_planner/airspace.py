"""Airspace: the scenario's no-fly zones and circular threat zones in the local frame,
as hard constraints (docs/model.md "Airspace").

`airspace_for(scenario)` -> `Airspace`: every no-fly polygon (its rings' edges, lon/lat
edges densified to <= `EDGE_STEP_KM` before projecting, as GeoJSON's edges are straight
in lon/lat) and every threat circle in local km, with floor and ceiling in local z_m.
A point is inside a zone when it is inside its footprint (even-odd rule over all
rings, so holes are holes) and floor <= z <= ceiling.

- `zone_at(x, y, z)`: which zone a point is in (-1: none), for refusing starts and
  targets and for the verification of flown polylines.
- `penetration_km(x, y, z)`: the optimizer's cost per sample, the distance (km) the
  sample would have to move to be `MARGIN_KM` outside the zone horizontally or
  `MARGIN_M` above / below it vertically, whichever is shorter (a metre of climb counts
  as `VERTICAL_KM_PER_M` km), 0 outside that margin.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydantic import BaseModel

from gcs_planner.scenario import NoFlyZones, Origin, Scenario, ThreatZone

if TYPE_CHECKING:
    from gcs_planner.geo.frame import LocalFrame

EDGE_STEP_KM = 0.5
# At most this many edges after densifying (the step grows for zones this long) and
# this many sample-edge pairs in one array (larger batches are done in blocks).
MAX_EDGES = 50_000
MAX_PAIRS = 2_000_000
# The margin the optimizer keeps from a zone: horizontally (an autopilot's tracking
# error, a fixed wing's turn past a waypoint) and vertically (as limits.min_clearance_m).
MARGIN_KM = 0.2
MARGIN_M = 30.0
# Climbing over (or under) a zone: 1 m of height counts as 10 m of sideways detour
# (about the 10 deg climb limit's ratio, tan(10 deg) = 0.18 ~ 1 / 5.7, made steeper:
# a climb also costs eq. (6) and eq. (7)).
VERTICAL_KM_PER_M = 0.01


@dataclass(frozen=True)
class Zone:
    """One zone. Polygon: edges (E, 4) [x0, y0, x1, y1] km of all its rings; circle:
    center_km, radius_km. floor_m / ceiling_m in local z_m (-inf / inf: unlimited)."""

    name: str
    kind: str  # "polygon" | "circle"
    floor_m: float
    ceiling_m: float
    bbox_km: tuple[float, float, float, float]  # x_lo, x_hi, y_lo, y_hi
    edges_km: np.ndarray | None = None
    center_km: tuple[float, float] | None = None
    radius_km: float = 0.0
    # the zone as given, for the fence export: polygon rings [[lon, lat], ...] (outer
    # rings only) or the circle's (lat, lon, radius_m)
    rings_lonlat: tuple = ()
    outline_km: np.ndarray | None = None  # the outer ring, local (M, 2)
    circle: tuple[float, float, float] | None = None

    @property
    def full_height(self) -> bool:
        """No floor and no ceiling: a fence can hold it (MAVLink fences are 2-D)."""
        return self.floor_m == -math.inf and self.ceiling_m == math.inf

    def _blocks(self, n: int) -> list[slice]:
        e = 1 if self.edges_km is None else len(self.edges_km)
        step = max(1, MAX_PAIRS // e)
        return [slice(i, i + step) for i in range(0, n, step)]

    def signed_distance_km(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Horizontal distance to the footprint's boundary, positive inside: (n,)."""
        if self.kind != "circle" and len(x) * len(self.edges_km) > MAX_PAIRS:
            return np.concatenate([self.signed_distance_km(x[b], y[b])
                                   for b in self._blocks(len(x))])
        if self.kind == "circle":
            cx, cy = self.center_km  # type: ignore[misc]
            return self.radius_km - np.hypot(x - cx, y - cy)
        e = self.edges_km
        x0, y0, x1, y1 = e[:, 0], e[:, 1], e[:, 2], e[:, 3]
        dx, dy = x1 - x0, y1 - y0
        px = x[:, None] - x0
        py = y[:, None] - y0
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        t = np.nan_to_num(t)
        dist = np.hypot(px - t * dx, py - t * dy).min(axis=1)
        return np.where(self.contains_xy(x, y), dist, -dist)

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Inside the footprint (boundary points count as inside for circles): (n,)."""
        if self.kind != "circle" and len(x) * len(self.edges_km) > MAX_PAIRS:
            return np.concatenate([self.contains_xy(x[b], y[b]) for b in self._blocks(len(x))])
        if self.kind == "circle":
            cx, cy = self.center_km  # type: ignore[misc]
            return np.hypot(x - cx, y - cy) <= self.radius_km
        e = self.edges_km
        x0, y0, x1, y1 = e[:, 0], e[:, 1], e[:, 2], e[:, 3]
        yy = y[:, None]
        straddle = (y0 > yy) != (y1 > yy)
        with np.errstate(invalid="ignore", divide="ignore"):
            cross_x = x0 + (yy - y0) * (x1 - x0) / (y1 - y0)
        crossing = straddle & (x[:, None] < cross_x)
        return (np.count_nonzero(crossing, axis=1) % 2) == 1

    def inside(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return (z >= self.floor_m) & (z <= self.ceiling_m) & self.contains_xy(x, y)


@dataclass(frozen=True)
class Airspace:
    zones: tuple[Zone, ...]

    def __bool__(self) -> bool:
        return bool(self.zones)

    def zone_at(self, x_km: np.ndarray, y_km: np.ndarray, z_m: np.ndarray) -> np.ndarray:
        """Index of the (first) zone each point is in, -1 for none: (n,)."""
        x, y, z = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (x_km, y_km, z_m))
        out = np.full(x.shape, -1, dtype=np.int64)
        for k, zone in enumerate(self.zones):
            x_lo, x_hi, y_lo, y_hi = zone.bbox_km
            cand = np.flatnonzero((out < 0) & (x >= x_lo) & (x <= x_hi) & (y >= y_lo)
                                  & (y <= y_hi) & (z >= zone.floor_m) & (z <= zone.ceiling_m))
            if cand.size:
                hit = cand[zone.contains_xy(x[cand], y[cand])]
                out[hit] = k
        return out

    def penetration_km(self, x_km: np.ndarray, y_km: np.ndarray, z_m: np.ndarray
                       ) -> np.ndarray:
        """The optimizer's penetration per sample, summed over the zones (module
        docstring); x_km, y_km, z_m (n,) -> (n,)."""
        pen = np.zeros(x_km.shape)
        for zone in self.zones:
            x_lo, x_hi, y_lo, y_hi = zone.bbox_km
            lo_z, hi_z = zone.floor_m - MARGIN_M, zone.ceiling_m + MARGIN_M
            cand = np.flatnonzero((x_km >= x_lo - MARGIN_KM) & (x_km <= x_hi + MARGIN_KM)
                                  & (y_km >= y_lo - MARGIN_KM) & (y_km <= y_hi + MARGIN_KM)
                                  & (z_m > lo_z) & (z_m < hi_z))
            if cand.size == 0:
                continue
            horizontal = zone.signed_distance_km(x_km[cand], y_km[cand]) + MARGIN_KM
            z = z_m[cand]
            vertical = np.minimum(z - lo_z, hi_z - z) * VERTICAL_KM_PER_M
            pen[cand] += np.maximum(np.minimum(horizontal, vertical), 0.0)
        return pen


def _edge_km(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Approximate lengths (km) of edges a -> b, (E, 2) lon/lat each."""
    return np.hypot((b[:, 0] - a[:, 0]) * 111.32 * np.cos(np.radians(0.5 * (a[:, 1] + b[:, 1]))),
                    (b[:, 1] - a[:, 1]) * 110.57)


def _densified(ring: list, step_km: float) -> np.ndarray:
    """A ring's vertices (lon, lat) with points every <= step_km inserted (linear in
    lon/lat): (M, 2)."""
    pts = np.asarray([p[:2] for p in ring], dtype=np.float64)
    out = [pts[:1]]
    lengths = _edge_km(pts[:-1], pts[1:])
    for a, b, km in zip(pts[:-1], pts[1:], lengths, strict=True):
        n = max(1, math.ceil(km / step_km))
        f = (np.arange(1, n + 1) / n)[:, None]
        out.append(a + f * (b - a))
    return np.concatenate(out)


def _polygon_zone(name: str, rings: list[list], floor: float, ceiling: float,
                  frame: LocalFrame, step_km: float) -> Zone:
    edges = []
    outline = None
    for ring in rings:
        ll = _densified(ring, step_km)
        x, y = frame.from_lonlat(ll[:, 0], ll[:, 1])
        edges.append(np.stack([x[:-1], y[:-1], x[1:], y[1:]], axis=1))
        if outline is None:
            outline = np.stack([x, y], axis=1)
    e = np.concatenate(edges)
    e.setflags(write=False)
    bbox = (float(min(e[:, 0].min(), e[:, 2].min())), float(max(e[:, 0].max(), e[:, 2].max())),
            float(min(e[:, 1].min(), e[:, 3].min())), float(max(e[:, 1].max(), e[:, 3].max())))
    return Zone(name=name, kind="polygon", floor_m=floor, ceiling_m=ceiling, bbox_km=bbox,
                edges_km=e, rings_lonlat=(tuple(tuple(p[:2]) for p in rings[0]),),
                outline_km=outline)


class _Parts(BaseModel):
    """What the zones depend on (the cache key, as JSON)."""

    origin: Origin
    no_fly: NoFlyZones | None
    threats: list[ThreatZone]


@functools.lru_cache(maxsize=32)
def _airspace(key: str) -> Airspace:
    from gcs_planner.geo.frame import LocalFrame

    parts = _Parts.model_validate_json(key)
    o = parts.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    zones: list[Zone] = []
    step_km = EDGE_STEP_KM
    if parts.no_fly is not None:
        total_km = 0.0
        for feature in parts.no_fly.features:
            g = feature.geometry
            for rings in ([g.coordinates] if g.type == "Polygon" else g.coordinates):
                for ring in rings:
                    pts = np.asarray([p[:2] for p in ring], dtype=np.float64)
                    total_km += float(_edge_km(pts[:-1], pts[1:]).sum())
        step_km = max(EDGE_STEP_KM, total_km / MAX_EDGES)
        for i, feature in enumerate(parts.no_fly.features):
            props = feature.properties
            label = f"no_fly.features.{i}"
            if props is not None and props.name:
                label += f" ({props.name})"
            floor = -math.inf if props is None or props.floor_m is None else (
                props.floor_m - o.alt_amsl_m)
            ceiling = math.inf if props is None or props.ceiling_m is None else (
                props.ceiling_m - o.alt_amsl_m)
            g = feature.geometry
            polygons = [g.coordinates] if g.type == "Polygon" else g.coordinates
            for j, rings in enumerate(polygons):
                name = label if len(polygons) == 1 else f"{label} polygon {j}"
                zones.append(_polygon_zone(name, rings, floor, ceiling, frame, step_km))
    for i, t in enumerate(parts.threats):
        x, y = frame.from_lonlat(np.array([t.center.lon_deg]), np.array([t.center.lat_deg]))
        r = t.radius_m / 1000.0
        cx, cy = float(x[0]), float(y[0])
        zones.append(Zone(name=f"threats.{i}", kind="circle", floor_m=-math.inf,
                          ceiling_m=t.height_m - o.alt_amsl_m,
                          bbox_km=(cx - r, cx + r, cy - r, cy + r), center_km=(cx, cy),
                          radius_km=r,
                          circle=(t.center.lat_deg, t.center.lon_deg, t.radius_m)))
    return Airspace(tuple(zones))


def airspace_for(scenario: Scenario) -> Airspace:
    """The scenario's zones in its local frame (cached per scenario)."""
    if scenario.no_fly is None and not scenario.threats:
        return Airspace(())
    parts = _Parts(origin=scenario.origin, no_fly=scenario.no_fly, threats=scenario.threats)
    return _airspace(parts.model_dump_json())
