"""Geofence export: the scenario's bounds and airspace as a MAVLink fence
(MAV_MISSION_TYPE_FENCE items) and as a QGroundControl `.plan` geoFence section.

What goes in (docs/model.md "Airspace", fence):
- one inclusion polygon: the bounds' outline (its four sides, 8 vertices each side,
  local -> WGS84), grown by `INCLUSION_MARGIN_M` on every side: a fixed wing's turn or
  loiter at a target on the edge must not breach it;
- an exclusion polygon per no-fly polygon and an exclusion circle per threat zone,
  unless the planned tracks fly over that zone's footprint (a zone with a floor or a
  ceiling that the plan over- or underflies): MAVLink fences are 2-D, such a fence
  would be breached by the plan itself; those are listed in `Fence.notes`.

Items (MAVLink common.xml, MAV_CMD_NAV_FENCE_*): polygon vertices with param1 = the
polygon's vertex count, circles with param1 = the radius (m); frame MAV_FRAME_GLOBAL,
x / y = lat / lon * 1e7, z = 0. ArduPilot (AC_PolyFence_loader) and PX4 take them
through the mission protocol with mission_type FENCE.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.airspace import airspace_for
from gcs_planner.result import FlightTrack
from gcs_planner.scenario import Scenario
from mission_export.geodesy import local_to_geodetic
from mission_export.items import FRAME_GLOBAL, MissionItemInt, deg_to_e7, e7_to_deg

MISSION_TYPE_FENCE = 1  # MAV_MISSION_TYPE_FENCE
CMD_FENCE_POLYGON_INCLUSION = 5001  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
CMD_FENCE_POLYGON_EXCLUSION = 5002  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CMD_FENCE_CIRCLE_INCLUSION = 5003  # MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CMD_FENCE_CIRCLE_EXCLUSION = 5004  # MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
FENCE_COMMANDS = {CMD_FENCE_POLYGON_INCLUSION, CMD_FENCE_POLYGON_EXCLUSION,
                  CMD_FENCE_CIRCLE_INCLUSION, CMD_FENCE_CIRCLE_EXCLUSION}
INCLUSION_MARGIN_M = 300.0
SIDE_VERTICES = 8
# ArduPilot keeps a polygon's vertices in its fence storage (~ 84 points on boards
# with 1 KB for it; SITL far more); a no-fly polygon is simplified to at most this many.
MAX_POLYGON_VERTICES = 64
# QGroundControl's geoFence section versions (GeoFenceController / QGCFencePolygon).
GEOFENCE_VERSION = 2
SHAPE_VERSION = 1


class FenceFormatError(ValueError):
    """Fence items or a geoFence section that do not make a fence."""


@dataclass(frozen=True)
class FencePolygon:
    inclusion: bool
    vertices: tuple[tuple[float, float], ...]  # (lat_deg, lon_deg), not closed


@dataclass(frozen=True)
class FenceCircle:
    inclusion: bool
    lat_deg: float
    lon_deg: float
    radius_m: float


@dataclass(frozen=True)
class Fence:
    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()
    notes: tuple[str, ...] = field(default=(), compare=False)

    def __bool__(self) -> bool:
        return bool(self.polygons or self.circles)


def _inclusion(scenario: Scenario) -> FencePolygon:
    b = scenario.bounds
    m = INCLUSION_MARGIN_M / 1000.0
    x0, x1, y0, y1 = b.x_km[0] - m, b.x_km[1] + m, b.y_km[0] - m, b.y_km[1] + m
    s = np.arange(SIDE_VERTICES) / SIDE_VERTICES
    xs = np.concatenate([x0 + s * (x1 - x0), np.full_like(s, x1), x1 - s * (x1 - x0),
                         np.full_like(s, x0)])
    ys = np.concatenate([np.full_like(s, y0), y0 + s * (y1 - y0), np.full_like(s, y1),
                         y1 - s * (y1 - y0)])
    lat, lon, _ = local_to_geodetic(scenario.origin, np.stack([xs, ys, 0 * xs], axis=1))
    return FencePolygon(True, tuple((float(a), float(o)) for a, o in zip(lat, lon, strict=True)))


def _simplified(ring: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    """A GeoJSON ring (lon, lat, closed) as fence vertices (lat, lon, open), every
    k-th vertex kept when longer than MAX_POLYGON_VERTICES."""
    pts = [(float(p[1]), float(p[0])) for p in ring[:-1]]
    if len(pts) > MAX_POLYGON_VERTICES:
        step = -(-len(pts) // MAX_POLYGON_VERTICES)
        pts = pts[::step]
    return tuple(pts)


def fence_for(scenario: Scenario, tracks: Sequence[FlightTrack] = ()) -> Fence:
    """The scenario's fence; zones whose footprint the tracks fly over are left out
    (see the module docstring)."""
    airspace = airspace_for(scenario)
    polygons = [_inclusion(scenario)]
    circles = []
    notes = []
    flown = [np.asarray(t.points_km, dtype=np.float64) for t in tracks]
    for zone in airspace.zones:
        over = False
        for pts in flown:
            n = max(2, int(np.ceil(np.abs(np.diff(pts[:, :2], axis=0)).sum() / 0.025)))
            d = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(d)])
            q = np.linspace(0.0, s[-1], n)
            x, y = np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])
            if zone.contains_xy(x, y).any():
                over = True
                break
        if over:
            notes.append(f"{zone.name}: not in the fence (the plan flies over or under it; "
                         "a MAVLink fence has no floor or ceiling)")
            continue
        if zone.kind == "circle":
            lat, lon, radius = zone.circle  # type: ignore[misc]
            circles.append(FenceCircle(False, lat, lon, radius))
        else:
            for ring in zone.rings_lonlat:
                polygons.append(FencePolygon(False, _simplified(ring)))
    return Fence(tuple(polygons), tuple(circles), tuple(notes))


def fence_items(fence: Fence) -> list[MissionItemInt]:
    """The fence as MISSION_ITEM_INTs (mission_type FENCE), seq from 0."""
    out: list[MissionItemInt] = []
    for poly in fence.polygons:
        cmd = CMD_FENCE_POLYGON_INCLUSION if poly.inclusion else CMD_FENCE_POLYGON_EXCLUSION
        for lat, lon in poly.vertices:
            out.append(MissionItemInt(seq=len(out), frame=FRAME_GLOBAL, command=cmd,
                                      param1=float(len(poly.vertices)), x=deg_to_e7(lat),
                                      y=deg_to_e7(lon), z=0.0, autocontinue=0,
                                      mission_type=MISSION_TYPE_FENCE))
    for c in fence.circles:
        cmd = CMD_FENCE_CIRCLE_INCLUSION if c.inclusion else CMD_FENCE_CIRCLE_EXCLUSION
        out.append(MissionItemInt(seq=len(out), frame=FRAME_GLOBAL, command=cmd,
                                  param1=float(c.radius_m), x=deg_to_e7(c.lat_deg),
                                  y=deg_to_e7(c.lon_deg), z=0.0, autocontinue=0,
                                  mission_type=MISSION_TYPE_FENCE))
    return out


def fence_from_items(items: Sequence[MissionItemInt]) -> Fence:
    """Fence items (as read back from a vehicle) -> Fence; FenceFormatError when the
    vertex counts do not add up."""
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (CMD_FENCE_CIRCLE_INCLUSION, CMD_FENCE_CIRCLE_EXCLUSION):
            circles.append(FenceCircle(it.command == CMD_FENCE_CIRCLE_INCLUSION,
                                       e7_to_deg(it.x), e7_to_deg(it.y), float(it.param1)))
            i += 1
            continue
        if it.command not in (CMD_FENCE_POLYGON_INCLUSION, CMD_FENCE_POLYGON_EXCLUSION):
            raise FenceFormatError(f"fence item {i}: command {it.command} is no fence item")
        n = int(round(it.param1))
        group = items[i:i + n]
        if n < 3 or len(group) < n or any(g.command != it.command for g in group):
            raise FenceFormatError(f"fence item {i}: a polygon of {n} vertices is incomplete")
        polygons.append(FencePolygon(it.command == CMD_FENCE_POLYGON_INCLUSION,
                                     tuple((e7_to_deg(g.x), e7_to_deg(g.y)) for g in group)))
        i += n
    return Fence(tuple(polygons), tuple(circles))


def geofence_section(fence: Fence) -> dict[str, Any]:
    """QGroundControl's `.plan` "geoFence" section."""
    return {
        "circles": [{"circle": {"center": [c.lat_deg, c.lon_deg], "radius": c.radius_m},
                     "inclusion": c.inclusion, "version": SHAPE_VERSION}
                    for c in fence.circles],
        "polygons": [{"inclusion": p.inclusion, "polygon": [list(v) for v in p.vertices],
                      "version": SHAPE_VERSION} for p in fence.polygons],
        "version": GEOFENCE_VERSION,
    }


def fence_from_section(section: Any, where: str = "geoFence") -> Fence:
    """A `.plan` geoFence section -> Fence (FenceFormatError naming the JSON path)."""
    if not isinstance(section, dict):
        raise FenceFormatError(f"{where}: expected an object")
    polygons, circles = [], []
    for k, p in enumerate(section.get("polygons", [])):
        w = f"{where}.polygons[{k}]"
        try:
            verts = tuple((float(a), float(o)) for a, o in p["polygon"])
            inclusion = bool(p["inclusion"])
        except (KeyError, TypeError, ValueError):
            raise FenceFormatError(f"{w}: expected {{inclusion, polygon: [[lat, lon], ...]}}"
                                   ) from None
        if len(verts) < 3:
            raise FenceFormatError(f"{w}: a polygon needs >= 3 vertices, got {len(verts)}")
        polygons.append(FencePolygon(inclusion, verts))
    for k, c in enumerate(section.get("circles", [])):
        w = f"{where}.circles[{k}]"
        try:
            (lat, lon), r = c["circle"]["center"], float(c["circle"]["radius"])
            circles.append(FenceCircle(bool(c["inclusion"]), float(lat), float(lon), r))
        except (KeyError, TypeError, ValueError):
            raise FenceFormatError(f"{w}: expected {{inclusion, circle: {{center, radius}}}}"
                                   ) from None
    return Fence(tuple(polygons), tuple(circles))


def fence_differences(sent: Sequence[MissionItemInt], read: Sequence[MissionItemInt]
                      ) -> list[str]:
    """What the read-back fence lacks of the sent one ([] when equal)."""
    if len(sent) != len(read):
        return [f"{len(read)} fence items read back, {len(sent)} sent"]
    out = []
    for a, b in zip(sent, read, strict=True):
        if (a.command, a.x, a.y) != (b.command, b.x, b.y) or abs(a.param1 - b.param1) > 0.5:
            out.append(f"fence item {a.seq}: sent command {a.command} at ({a.x}, {a.y}) "
                       f"p1 {a.param1:g}, read command {b.command} at ({b.x}, {b.y}) "
                       f"p1 {b.param1:g}")
    return out
