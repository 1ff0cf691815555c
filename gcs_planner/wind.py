"""A constant wind and the ground speed it gives along a track (the wind triangle).

A vehicle holding true airspeed `tas` on a track of unit direction `u` crabs into the
cross wind and makes good, along the track,

    ground = sqrt(tas^2 - w_cross^2) + w_along,

where w_along / w_cross are the wind's components along / across `u`. It cannot hold the
track when |w_cross| >= tas, nor make headway when ground <= 0: both are errors that name
the numbers. Directions follow meteorology: `from_deg` is where the wind blows FROM,
degrees true (clockwise from north), so a wind from 270 blows towards the east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class WindError(ValueError):
    """A track the vehicle cannot fly in this wind; the message has the numbers."""


@dataclass(frozen=True)
class Wind:
    """speed_mps >= 0 blowing from from_deg (degrees true)."""

    speed_mps: float
    from_deg: float

    @property
    def velocity_en_mps(self) -> tuple[float, float]:
        """(east, north) velocity of the air mass, m/s."""
        to = math.radians(self.from_deg + 180.0)
        return self.speed_mps * math.sin(to), self.speed_mps * math.cos(to)


CALM = Wind(0.0, 0.0)


def wind_components(wind: Wind, direction_en: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, cross) wind components for tracks of direction `direction_en` ((K, 2)
    east/north, any length; zero-length rows give 0, 0)."""
    d = np.asarray(direction_en, dtype=np.float64).reshape(-1, 2)
    n = np.hypot(d[:, 0], d[:, 1])
    u = np.divide(d, n[:, None], out=np.zeros_like(d), where=n[:, None] > 0.0)
    we, wn = wind.velocity_en_mps
    along = u[:, 0] * we + u[:, 1] * wn
    cross = -u[:, 1] * we + u[:, 0] * wn
    return along, cross


def ground_speed(tas_mps: np.ndarray | float, along_mps: np.ndarray,
                 cross_mps: np.ndarray) -> np.ndarray:
    """Ground speed along each track for true airspeed(s) `tas_mps` (broadcast)."""
    tas = np.asarray(tas_mps, dtype=np.float64)
    along = np.asarray(along_mps, dtype=np.float64)
    cross = np.asarray(cross_mps, dtype=np.float64)
    head = tas * tas - cross * cross
    if np.any(head <= 0.0):
        k = int(np.argmin(np.broadcast_to(head, np.broadcast(tas, cross).shape)))
        c = float(np.broadcast_to(cross, head.shape).flat[k])
        v = float(np.broadcast_to(tas, head.shape).flat[k])
        raise WindError(f"a cross wind of {abs(c):.1f} m/s is at least the true airspeed "
                        f"{v:.1f} m/s: the track cannot be held")
    g = np.sqrt(head) + along
    if np.any(g <= 0.0):
        k = int(np.argmin(g))
        raise WindError(f"a head wind of {-float(np.broadcast_to(along, g.shape).flat[k]):.1f} "
                        f"m/s stops a vehicle at {float(np.broadcast_to(tas, g.shape).flat[k]):.1f}"
                        " m/s true airspeed: no headway")
    return g


def air_speed_for_ground(ground_mps: np.ndarray | float, along_mps: np.ndarray,
                         cross_mps: np.ndarray) -> np.ndarray:
    """The true airspeed that makes `ground_mps` good along each track (the inverse of
    `ground_speed`): |ground u - w|."""
    g = np.asarray(ground_mps, dtype=np.float64)
    return np.sqrt((g - along_mps) ** 2 + np.asarray(cross_mps) ** 2)


def wind_of(scenario: object) -> Wind | None:
    """The scenario's `wind` as a Wind (None when it has none or it is calm)."""
    w = getattr(scenario, "wind", None)
    if w is None or w.speed_mps == 0.0:
        return None
    return Wind(float(w.speed_mps), float(w.from_deg))
