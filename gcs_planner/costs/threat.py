"""Peak threat cost, eq. (8)-(10), with the exact contour of the Gaussian peaks.

Eq. (9)-(10) approximate each peak by a cone of slope theta: at flying height h the
peak's radius is R_T(h) = (H - h) / tan(theta), and a sample closer than
R_T + d_Tmin to the peak's axis is threatened by R_T + d_Tmin - d_T. Our peaks are
the Gaussians of eq. (2), so the radius is exact instead: peak k rises above height
z where its normalised distance rho = |((x - x0) / xs, (y - y0) / ys)| is below
r(z) = sqrt(ln(H / z)). A sample at altitude z is scored against the contour at
z_eff = z - margin (the UAV's safe height: "the flying height is set higher than the
terrain", sec. 2.2), floored at Z_FLOOR_M:

    penetration_k = s_k * max(0, r(z_eff) + d_Tmin / s_k - rho)   [km]
    (0 when z_eff >= H: above the peak, eq. 9), s_k = sqrt(xs * ys).

J_threat is the penetration integrated along the path (sum over the m samples of each
segment, times the segment's ground length / m), normalised by d_Tmin^2: crossing the
d_Tmin band around a contour for a few d_Tmin costs ~1; cutting through a peak ~100.

Speed: only a few per cent of sample-peak pairs are ever near a contour. A squared
prefilter, rho^2 < (1 + delta) r^2 + delta + delta^2 (>= (r + delta)^2, as
2 r <= r^2 + 1), needs no square root or logarithm per pair; being linear in
r^2 = ln H - ln z_eff it is one matrix product of per-sample features
[x^2, y^2, x, y, ln z_eff, 1] with per-peak coefficients. The exact penetration is
then computed on the few pairs that pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_planner.terrain import TerrainModel, TerrainSurface

# d_Tmin of eq. (9): the horizontal margin kept from a peak's contour, km.
D_TMIN_KM = 0.5
# A peak contributing less than this height (m) is no threat (keeps ln finite).
Z_FLOOR_M = 1.0


@dataclass(frozen=True)
class ThreatField:
    """Per-peak constants, arrays of shape (P,)."""

    log_height: np.ndarray
    scale_km: np.ndarray  # s_k = sqrt(xs * ys)
    delta: np.ndarray  # d_Tmin / s_k, normalised
    x0_km: np.ndarray
    y0_km: np.ndarray
    inv_xs2: np.ndarray
    inv_ys2: np.ndarray
    prefilter: np.ndarray  # (6, P) coefficients of [x^2, y^2, x, y, ln z_eff, 1]
    d_tmin_km: float

    z_floor_m = Z_FLOOR_M

    def __post_init__(self) -> None:
        # The per-peak constants the exact penetration needs, one row each, so that
        # one np.take gathers them all for the pairs that pass the prefilter.
        table = np.stack([self.x0_km, self.y0_km, self.inv_xs2, self.inv_ys2,
                          self.log_height, self.delta, self.scale_km]).astype(np.float64)
        table.setflags(write=False)
        object.__setattr__(self, "_peak_table", table)
        object.__setattr__(self, "_prefilter_t", np.ascontiguousarray(self.prefilter.T))

    @classmethod
    def from_terrain(cls, terrain: TerrainModel, d_tmin_km: float = D_TMIN_KM) -> ThreatField:
        h = np.asarray(terrain.h_m, dtype=np.float64)
        x0 = np.asarray(terrain.x0_km, dtype=np.float64)
        y0 = np.asarray(terrain.y0_km, dtype=np.float64)
        a = 1.0 / np.asarray(terrain.xs_km, dtype=np.float64) ** 2
        b = 1.0 / np.asarray(terrain.ys_km, dtype=np.float64) ** 2
        scale = np.sqrt(np.asarray(terrain.xs_km) * np.asarray(terrain.ys_km))
        delta = d_tmin_km / scale
        log_h = np.log(h)
        # g = rho^2 - (1 + delta) (ln H - ln z) - delta - delta^2 < 0 is necessary
        # for a penetration.
        prefilter = np.stack([
            a, b, -2.0 * a * x0, -2.0 * b * y0, 1.0 + delta,
            a * x0 * x0 + b * y0 * y0 - (1.0 + delta) * log_h - delta - delta * delta,
        ])
        return cls(log_h, scale, delta, x0, y0, a, b, prefilter, d_tmin_km)

    @property
    def peaks(self) -> int:
        return self.log_height.shape[0]

    def penetration_integral(self, x_km: np.ndarray, y_km: np.ndarray, z_eff_m: np.ndarray,
                             ds_km: np.ndarray) -> np.ndarray:
        """Sum over samples and peaks of penetration_k * ds, km^2.

        x_km, y_km, z_eff_m, ds_km: (R, S) samples of R paths (z_eff already floored
        at Z_FLOOR_M); returns (R,).
        """
        rows, samples = x_km.shape
        f = self.feature_buffer(rows * samples)
        f[2] = x_km.reshape(-1)
        f[3] = y_km.reshape(-1)
        f[4] = z_eff_m.reshape(-1)
        return self.penetration_of_features(f, ds_km.reshape(-1), rows, samples)

    @staticmethod
    def feature_buffer(size: int) -> np.ndarray:
        """An empty (6, size) feature array with its constant row set."""
        f = np.empty((6, size))
        f[5] = 1.0
        return f

    def penetration_of_features(self, f: np.ndarray, ds_km: np.ndarray, rows: int,
                                samples: int, ds_every: int = 1) -> np.ndarray:
        """`penetration_integral` of samples given as features f (6, R*S) whose rows
        2, 3, 4, 5 hold x_km, y_km, z_eff (m, floored), 1 (rows 0, 1 are filled here,
        row 4 becomes ln z_eff), ds_km (R*S / ds_every,): sample i weighs
        ds_km[i // ds_every] (e.g. one value per segment of ds_every samples): (R,)."""
        out = np.zeros(rows)
        if self.peaks == 0:
            return out
        np.log(f[4], out=f[4])
        np.multiply(f[2:4], f[2:4], out=f[0:2])  # x^2, y^2
        g = self._prefilter_t @ f  # (P, R*S)
        hit = (g < 1e-9).reshape(-1).nonzero()[0]  # np.flatnonzero without its wrapper
        if hit.size == 0:
            return out
        peak, sample = np.divmod(hit, rows * samples)
        table = self._peak_table.take(peak, axis=1)
        _, _, _, _, log_h, delta, scale = table
        pos = f[2:5].take(sample, axis=1)  # x, y, ln z_eff
        xy = pos[:2]
        xy -= table[:2]
        xy *= xy
        xy *= table[2:4]
        xs, ys, log_z = pos
        xs += ys
        rho = np.sqrt(xs, out=xs)
        r2 = np.subtract(log_h, log_z, out=log_h)
        pen = np.sqrt(np.maximum(r2, 0.0, out=ys), out=ys)
        pen += delta
        pen -= rho
        # No penetration outside the band (pen < 0) or above the peak (r2 <= 0).
        np.maximum(pen, 0.0, out=pen)
        pen *= r2 > 0.0
        pen *= scale
        pen *= ds_km.take(sample if ds_every == 1 else sample // ds_every)
        return np.bincount(sample // samples, weights=pen, minlength=rows)


@dataclass(frozen=True)
class DemThreatField:
    """Eq. (8)-(10) on a DEM (docs/model.md "Threat on a DEM").

    Eq. (10)'s cone, R_T(h) = (H - h) / tan(theta) with theta "the slope of the
    terrain", makes a sample's penetration R_T(h) + d_Tmin - d_T; for a cone,
    R_T(h) - d_T = (terrain(x, y) - h) / tan(theta): the horizontal distance to the
    contour at height h. On a DEM the same with theta the local slope of the terrain
    under the sample (the slope of its DEM cell, floored at TAN_THETA_MIN: a plain's
    contour is not infinitely far):

        penetration = max(0, d_Tmin + (terrain(x, y) - z_eff) / tan(theta))   [km]

    z_eff = z - margin as for the peaks (not floored: a DEM may lie below sea level).
    Integrated and normalised like ThreatField's.
    """

    terrain: TerrainSurface  # a DemTerrain (its height_and_slope_m)
    d_tmin_km: float = D_TMIN_KM

    z_floor_m = -np.inf

    @staticmethod
    def feature_buffer(size: int) -> np.ndarray:
        """An empty (6, size) feature array (rows 2, 3, 4: x_km, y_km, z_eff_m)."""
        return ThreatField.feature_buffer(size)

    def penetration_of_features(self, f: np.ndarray, ds_km: np.ndarray, rows: int,
                                samples: int, ds_every: int = 1) -> np.ndarray:
        """As ThreatField.penetration_of_features: samples in rows 2, 3, 4 of f
        (x_km, y_km, z_eff m), sample i weighing ds_km[i // ds_every]: (R,)."""
        x_m = np.multiply(f[2], 1000.0)
        y_m = np.multiply(f[3], 1000.0)
        ground, km_per_m = self.terrain.height_and_slope_m(x_m, y_m)
        pen = np.subtract(ground, f[4], out=ground)
        pen *= km_per_m  # / tan(theta), in km
        pen += self.d_tmin_km
        np.maximum(pen, 0.0, out=pen)
        per = np.add.reduce(pen.reshape(-1, ds_every), axis=1)
        per *= ds_km
        return np.add.reduce(per.reshape(rows, -1), axis=1)

    def penetration_integral(self, x_km: np.ndarray, y_km: np.ndarray, z_eff_m: np.ndarray,
                             ds_km: np.ndarray) -> np.ndarray:
        """Sum over samples of penetration * ds, km^2; (R, S) arrays -> (R,)."""
        rows, samples = x_km.shape
        f = self.feature_buffer(rows * samples)
        f[2], f[3], f[4] = x_km.reshape(-1), y_km.reshape(-1), z_eff_m.reshape(-1)
        return self.penetration_of_features(f, ds_km.reshape(-1), rows, samples)


def threat_field_for(terrain: TerrainSurface, d_tmin_km: float = D_TMIN_KM
                     ) -> ThreatField | DemThreatField:
    """The threat term's field: the Gaussian peaks' exact contours on the analytic
    terrain, the local-slope form of eq. (10) on a DEM."""
    if isinstance(terrain, TerrainModel):
        return ThreatField.from_terrain(terrain, d_tmin_km)
    return DemThreatField(terrain, d_tmin_km)


def threat_cost(field: ThreatField | DemThreatField, x_km: np.ndarray, y_km: np.ndarray,
                z_m: np.ndarray,
                margin_m: np.ndarray, ds_km: np.ndarray) -> np.ndarray:
    """k4 * J_threat of paths sampled at (..., S): x_km, y_km, z_m, ds_km (..., S);
    margin_m the vertical margin per sample, broadcastable to them. Returns (...)."""
    z_eff = np.maximum(z_m - margin_m, field.z_floor_m)
    lead = z_eff.shape[:-1]
    s = z_eff.shape[-1]
    integral = field.penetration_integral(
        np.reshape(x_km, (-1, s)), np.reshape(y_km, (-1, s)), z_eff.reshape(-1, s),
        np.reshape(ds_km, (-1, s)))
    return integral.reshape(lead) / (field.d_tmin_km * field.d_tmin_km)
