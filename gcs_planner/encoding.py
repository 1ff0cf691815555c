"""Path encoding, sec. 3.2.1: a wolf's position -> a UAV's waypoints.

The paper spaces the K waypoints equally along the x axis and searches y and z; that
fails for a UAV flying north. Here the stations are equally spaced along each UAV's
start->target line (in the horizontal plane) and the search variables are, per
waypoint, the cross-track offset from that line (km, positive to the left) and the
altitude z (m). A decision vector of one UAV is `[offset_1..offset_K, z_1..z_K]`
(D = 2K). The bounds on the offsets keep every waypoint inside the planning space
(and inside a corridor around the line).

The altitude is searched as height above the terrain under the waypoint (the path
point's z is that plus the terrain, clipped to the space's z_m): eq. (7) scores that
height, and searching it directly keeps the waypoint's best altitude independent of
its offset (with absolute z, every sideways move also changes the height cost).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_planner.scenario import Scenario
from gcs_planner.terrain import TerrainModel, TerrainSurface, terrain_for
from gcs_planner.units import KM_KM_M_TO_M

# Half-width of the search corridor as a fraction of the start->target ground
# distance: a detour wider than this is never shorter than a climb (docs/model.md).
CORRIDOR_HALF_WIDTH = 0.25


@dataclass(frozen=True)
class FastTerrain:
    """Eq. (3) as TerrainModel.height, in fewer array operations for the hot loop.

    Per point the features are [x^2, y^2, x, y, 1, r] (r = |(x, y)|). One matrix
    product of them with `linear` (5 + P, 6) gives the five arguments of eq. (1)'s
    sines and cosines (a cosine as the sine of its argument plus pi/2) and the
    peaks' exponents -rho^2; one sine call and one exponential call, and two
    weighted sums (`base` (5,), `heights` (P,)) give z1 and z2 (tested equal to
    TerrainModel to rounding)."""

    model: TerrainModel
    linear: np.ndarray  # (5 + P, 6)
    base: np.ndarray  # (5,) weights of the five sines
    heights: np.ndarray  # (P,)

    @classmethod
    def from_model(cls, model: TerrainModel) -> FastTerrain:
        m = model
        a = -1.0 / np.asarray(m.xs_km) ** 2
        b = -1.0 / np.asarray(m.ys_km) ** 2
        x0, y0 = np.asarray(m.x0_km), np.asarray(m.y0_km)
        half_pi = 0.5 * np.pi
        # Columns: x^2, y^2, x, y, 1, r. Eq. (1): sin(y + a), b sin(x), c cos(d r),
        # (e + g) cos(y), f sin(f r).
        trig = np.array([
            [0.0, 0.0, 0.0, 1.0, m.a, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, half_pi, m.d],
            [0.0, 0.0, 0.0, 1.0, half_pi, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, m.f],
        ])
        exponent = np.stack([a, b, -2.0 * a * x0, -2.0 * b * y0, a * x0 * x0 + b * y0 * y0,
                             np.zeros_like(a)], 1).reshape(-1, 6)
        linear = np.concatenate([trig, exponent])
        base = np.array([1.0, m.b, m.c, m.e + m.g, m.f])
        for arr in (linear, base):
            arr.setflags(write=False)
        return cls(model, linear, base, np.asarray(m.h_m, dtype=np.float64))

    def height(self, x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
        """Terrain height (m) at x_km, y_km of the same shape."""
        f = np.empty((6, x_km.size))
        f[2] = x_km.reshape(-1)
        f[3] = y_km.reshape(-1)
        return self._height_of_features(f, x_km.shape)

    def height_of_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """`height` at x_m, y_m given in m (converted straight into the work array)."""
        shape = x_m.shape
        f = np.empty((6, x_m.size))
        np.multiply(x_m, 0.001, out=f[2].reshape(shape))
        np.multiply(y_m, 0.001, out=f[3].reshape(shape))
        return self._height_of_features(f, shape)

    def height_of_xy_m(self, xy_m: np.ndarray) -> np.ndarray:
        """`height` at points xy_m (2, ...) given in m: (...)."""
        shape = xy_m.shape[1:]
        f = np.empty((6, xy_m[0].size))
        np.multiply(xy_m, 0.001, out=f[2:4].reshape(xy_m.shape))
        return self._height_of_features(f, shape)

    def _height_of_features(self, f: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """Eq. (3) at the points in rows 2, 3 (x, y km) of f (6, n); f is overwritten."""
        np.multiply(f[2:4], f[2:4], out=f[0:2])
        f[4] = 1.0
        np.add(f[0], f[1], out=f[5])
        np.sqrt(f[5], out=f[5])
        g = self.linear @ f  # (5 + P, n)
        np.sin(g[:5], out=g[:5])
        z1 = self.base @ g[:5]
        if len(self.heights):  # no peaks: z2 = 0 as in TerrainModel
            np.exp(g[5:], out=g[5:])
            np.maximum(z1, self.heights @ g[5:], out=z1)  # eq. (3)
        else:
            np.maximum(z1, 0.0, out=z1)
        return z1.reshape(shape)


def hot_terrain(terrain: TerrainSurface) -> FastTerrain | TerrainSurface:
    """The sampler of the hot loop (`height_of_m`, `height_of_xy_m`): eq. (3) as
    FastTerrain, a DEM itself (its samplers skip the coverage checks: the candidates
    stay inside the bounds, which lie on data)."""
    return FastTerrain.from_model(terrain) if isinstance(terrain, TerrainModel) else terrain


@dataclass(frozen=True)
class PathEncoding:
    """Stations along each UAV's start->target line.

    starts, targets: (U, 3) `[x_km, y_km, z_m]`; start z raised to the ground if it
    lies below it (docs/model.md "Encoding": the UAV takes off from there).
    stations_km: (U, K, 2) the waypoints' positions with zero offset.
    normals: (U, 2) unit vectors, 90 degrees left of the start->target direction.
    lower, upper: (U, 2K) bounds of the decision variables.
    """

    starts: np.ndarray
    targets: np.ndarray
    stations_km: np.ndarray
    normals: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    terrain: TerrainSurface
    z_range_m: tuple[float, float]

    def __post_init__(self) -> None:
        # The same geometry in m, laid out for decode_m's broadcasting.
        scale = KM_KM_M_TO_M
        object.__setattr__(self, "ground", hot_terrain(self.terrain))
        object.__setattr__(self, "_lower3", self.lower[:, None, :])
        object.__setattr__(self, "_upper3", self.upper[:, None, :])
        object.__setattr__(self, "_start_m", (self.starts * scale).T[:, :, None].copy())
        object.__setattr__(self, "_target_m", (self.targets * scale).T[:, :, None].copy())
        object.__setattr__(self, "_normals_m", (1000.0 * self.normals.T)[:, :, None, None].copy())
        object.__setattr__(self, "_stations_m",
                           (1000.0 * self.stations_km.transpose(2, 0, 1))[:, :, None, :].copy())

    @property
    def waypoints(self) -> int:
        return self.stations_km.shape[1]

    @property
    def dim(self) -> int:
        return 2 * self.waypoints

    @classmethod
    def from_scenario(cls, scenario: Scenario, waypoints: int | None = None) -> PathEncoding:
        k = scenario.planner.waypoints if waypoints is None else waypoints
        terrain = terrain_for(scenario)
        starts = np.array([u.start for u in scenario.fleet], dtype=np.float64)
        targets = np.array([u.target for u in scenario.fleet], dtype=np.float64)
        starts[:, 2] = np.maximum(starts[:, 2], terrain.height(starts[:, 0], starts[:, 1]))
        delta = targets[:, :2] - starts[:, :2]
        ground_km = np.hypot(delta[:, 0], delta[:, 1])
        direction = delta / ground_km[:, None]
        normals = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
        fractions = np.arange(1, k + 1, dtype=np.float64) / (k + 1)
        stations = starts[:, None, :2] + fractions[None, :, None] * delta[:, None, :]

        half_width = CORRIDOR_HALF_WIDTH * ground_km[:, None]
        off_lo = np.broadcast_to(-half_width, stations.shape[:2]).copy()
        off_hi = np.broadcast_to(half_width, stations.shape[:2]).copy()
        b = scenario.bounds
        for axis, (lo, hi) in enumerate((b.x_km, b.y_km)):
            n = normals[:, axis][:, None]
            p = stations[..., axis]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (lo - p) / n
                t2 = (hi - p) / n
            moving = np.broadcast_to(np.abs(n) > 1e-12, p.shape)
            off_lo = np.where(moving, np.maximum(off_lo, np.minimum(t1, t2)), off_lo)
            off_hi = np.where(moving, np.minimum(off_hi, np.maximum(t1, t2)), off_hi)
        # Stations lie inside the (convex) bounds, so 0 is always in [off_lo, off_hi];
        # rounding could still cross them by an ulp.
        off_lo = np.minimum(off_lo, 0.0)
        off_hi = np.maximum(off_hi, 0.0)
        z_lo = np.zeros((len(starts), k))
        z_hi = np.full((len(starts), k), b.z_m[1] - b.z_m[0])
        lower = np.concatenate([off_lo, z_lo], axis=1)
        upper = np.concatenate([off_hi, z_hi], axis=1)
        for arr in (starts, targets, stations, normals, lower, upper):
            arr.setflags(write=False)
        return cls(starts, targets, stations, normals, lower, upper, terrain,
                   (float(b.z_m[0]), float(b.z_m[1])))

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Boundary control: x (U, N, D) clipped into [lower, upper] in place; returned."""
        np.minimum(x, self._upper3, out=x)
        return np.maximum(x, self._lower3, out=x)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """Decision vectors x (U, N, D) -> paths (U, N, K+2, 3) `[x_km, y_km, z_m]`:
        start, P1..PK, target."""
        return np.stack(self.decode_xyz(x), axis=-1)

    def decode_xyz(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Decision vectors x (U, N, D) -> the paths' x_km, y_km, z_m, each (U, N, K+2)."""
        p, _ = self.decode_m(x)
        return p[0] / 1000.0, p[1] / 1000.0, p[2]

    def decode_m(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Decision vectors x (U, N, D) -> (paths (3, U, N, K+2) with x, y, z all in m,
        the terrain height (U, N, K) under P1..PK)."""
        u, n, _ = x.shape
        k = self.waypoints
        out = np.empty((3, u, n, k + 2))
        out[:, :, :, 0] = self._start_m
        out[:, :, :, -1] = self._target_m
        np.multiply(x[None, :, :, :k], self._normals_m, out=out[:2, :, :, 1:-1])
        out[:2, :, :, 1:-1] += self._stations_m
        ground = self.ground.height_of_xy_m(out[:2, :, :, 1:-1])
        np.add(ground, x[..., k:], out=out[2, :, :, 1:-1])
        z = out[2, :, :, 1:-1]
        np.minimum(z, self.z_range_m[1], out=z)
        np.maximum(z, self.z_range_m[0], out=z)
        return out, ground

    def encode_straight(self, height_m: np.ndarray) -> np.ndarray:
        """The straight line at heights above terrain height_m (U, K): vectors (U, D)."""
        return np.concatenate([np.zeros_like(height_m), height_m], axis=1)
