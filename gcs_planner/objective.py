"""The fleet objective, eq. (4): J = w1 k1 J_fuel + ... + w5 k5 J_coop per UAV.

`FleetObjective.from_scenario(scenario)` builds it once; every evaluation takes the
whole fleet's population at once, decision vectors X of shape (U, N, D), and works
on array operations over (U, N, K, 3) (no loop over wolves, waypoints or samples).

The cooperation term couples the UAVs; everything else is per path. So the work is
split: `path_costs(X)` gives the four per-path terms, the lengths, time windows and
arc-length tracks; `coop(...)` scores windows and tracks against other UAVs' (time
cooperation, eq. 11-12, and separation); `total(...)` weighs them.
`evaluate` and `evaluate_flat` put the pieces together for outside callers
(benchmarks running other optimizers on the same objective).
Over 400 lines on purpose: the hot loop's buffers and array layout are shared by
every step of an evaluation and kept together so their shapes stay visible; the
terms' arithmetic lives in `costs/`, one module a term.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from gcs_planner.airspace import Airspace, airspace_for
from gcs_planner.costs.airspace import airspace_cost
from gcs_planner.costs.angle import angle_cost
from gcs_planner.costs.coop import (
    SEPARATION_PIECES,
    arc_resample,
    coop_cost,
    references_closest_m,
    separation_against,
    separation_cost,
)
from gcs_planner.costs.fuel import fuel_cost
from gcs_planner.costs.height import height_cost
from gcs_planner.costs.sweep import separation_swept
from gcs_planner.costs.threat import DemThreatField, ThreatField, threat_field_for
from gcs_planner.costs.turn import turn_cost
from gcs_planner.encoding import PathEncoding
from gcs_planner.scenario import Scenario
from gcs_planner.terrain import TerrainSurface, terrain_for
from gcs_planner.turns import turn_radius_m
from gcs_planner.vehicles import profile_for

# m of eq. (8): samples per segment (the segment's end included, its start being
# the previous segment's end).
SAMPLES_PER_SEGMENT = 10
# Safe heights below this are raised to it (eq. 7 divides by the safe height).
MIN_SAFE_HEIGHT_M = 1.0
# The latest arrival of a UAV that may hold without limit (a window open above):
# finite, so that two open windows overlap (cost 0) instead of giving inf / inf.
OPEN_WINDOW_S = 1e9
# Rows of PathCosts.terms.
TERM_ROWS = 9
# The takeoff climb ends (and a hold is flown) this far along the first leg at most
# (the export refuses a takeoff run longer than 0.8 of the first leg).
HOLD_RUN_MAX_FRACTION = 0.8
# The export's takeoff ends this far above the safe height (mission_export's
# TAKEOFF_MARGIN_M): where the hold is, through the profile's takeoff run.
TAKEOFF_MARGIN_M = 10.0
# From this many UAVs on, the separation term finds its pairs by sort-and-sweep on
# space-time boxes (costs/sweep.py: work ~ the pairs near each other); below, the
# pairs pruned against the alphas' closest approach (cheaper for a few UAVs). Both
# give separation_cost's values.
SWEEP_MIN_UAVS = 8


@functools.lru_cache(maxsize=64)
def _row_starts(u: int, n: int) -> np.ndarray:
    """(U, 1) flat index of each UAV's first candidate in a (U, N) array (cached)."""
    out = n * np.arange(u)[:, None]
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class PathCosts:
    """Per-path results of candidates, U UAVs x N candidates.

    terms (9, U, N): the normalised terms of eq. (4) fuel, angle, height, threat,
    their weighted sum `base` (w1..w4, and the turn term with w2), the 3-D length in
    m, the time window [lo_s, hi_s] (hi_s with the UAV's longest hold added, open
    above when unlimited) and the turn term (costs/turn.py); track (3, U, N, P+1):
    the path at equal arc-length fractions (m);
    near_end (U, N, P): pieces of the track near a shared target.
    """

    terms: np.ndarray
    track: np.ndarray
    near_end: np.ndarray

    fuel = property(lambda self: self.terms[0])
    angle = property(lambda self: self.terms[1])
    height = property(lambda self: self.terms[2])
    threat = property(lambda self: self.terms[3])
    base = property(lambda self: self.terms[4])
    length_m = property(lambda self: self.terms[5])
    lo_s = property(lambda self: self.terms[6])
    hi_s = property(lambda self: self.terms[7])
    turn = property(lambda self: self.terms[8])

    def take(self, index: np.ndarray) -> PathCosts:
        """The candidates index (U, M) of each UAV: PathCosts of shape (U, M)."""
        u, n = self.near_end.shape[:2]
        flat = (index + _row_starts(u, n)).reshape(-1)
        shape = index.shape
        return PathCosts(
            self.terms.reshape(TERM_ROWS, u * n).take(flat, axis=1)
            .reshape((TERM_ROWS,) + shape),
            self.track.reshape(3, u * n, -1).take(flat, axis=1).reshape((3,) + shape + (-1,)),
            self.near_end.reshape(u * n, -1).take(flat, axis=0).reshape(shape + (-1,)))

    def columns(self, start: int, stop: int) -> PathCosts:
        """Candidates start..stop-1 of every UAV: PathCosts (U, stop - start)."""
        return PathCosts(self.terms[:, :, start:stop], self.track[:, :, start:stop],
                         self.near_end[:, start:stop])

    def join(self, other: PathCosts) -> PathCosts:
        """Candidates of self, then of other, along the candidate axis."""
        return PathCosts(np.concatenate([self.terms, other.terms], axis=2),
                         np.concatenate([self.track, other.track], axis=2),
                         np.concatenate([self.near_end, other.near_end], axis=1))

    def where(self, mask: np.ndarray, other: PathCosts) -> PathCosts:
        """Candidate-wise choice: self where mask (U, N), else other."""
        return PathCosts(np.where(mask, self.terms, other.terms),
                         np.where(mask[:, :, None], self.track, other.track),
                         np.where(mask[:, :, None], self.near_end, other.near_end))


@dataclass(frozen=True)
class FleetObjective:
    """Eq. (4) for a scenario's fleet.

    dim: decision variables per UAV (2K: cross-track offsets in km, then altitudes in m).
    lower, upper: (U, D) bounds. U = len(scenario.fleet).
    Reuses scratch buffers between evaluations: one objective per run (thread).
    """

    encoding: PathEncoding
    terrain: TerrainSurface
    threat_field: ThreatField | DemThreatField
    weights: tuple[float, float, float, float, float]  # w1..w5
    safe_height_m: np.ndarray  # (U,) the effective safth: max(safth, min clearance)
    vmin_mps: np.ndarray  # (U,)
    vmax_mps: np.ndarray  # (U,)
    straight_m: np.ndarray  # (U,) 3-D start->target distance
    max_climb_rad: float
    max_dive_rad: float
    samples_per_segment: int
    margin_m: np.ndarray  # (U, 1, S) vertical threat margin of each sample
    min_clearance_m: float
    min_separation_m: float
    shared_target_radius_m: float
    shares_target: np.ndarray  # (U, U) targets within shared_target_radius_m
    separation_pieces: int
    turn_radius_m: np.ndarray  # (U,) the tightest turn at vmax (0: may stop and turn)
    hold_s: np.ndarray  # (U, 1) longest hold added to the window (OPEN_WINDOW_S: no limit)
    hold_run_m: np.ndarray  # (U,) ground run of the takeoff climb, where a hold is flown
    airspace: Airspace = Airspace(())  # no-fly and threat zones (a hard constraint)

    def __post_init__(self) -> None:
        m, p = self.samples_per_segment, self.separation_pieces
        k2 = self.encoding.waypoints + 2
        f = np.arange(1, m + 1, dtype=np.float64) / m
        # Sample j of segment i is (1 - f_j) P_i + f_j P_{i+1}: an interpolation matrix.
        interp = np.zeros((k2, (k2 - 1) * m))
        for i in range(k2 - 1):
            interp[i, i * m:(i + 1) * m] = 1.0 - f
            interp[i + 1, i * m:(i + 1) * m] = f
        derived = {
            "_fractions": f,
            "_interp": interp,
            "_interp_km": interp * 0.001,
            # x, y (to km) and z (m) of the samples in one batched matrix product.
            "_interp_xyz": np.stack([interp * 0.001, interp * 0.001, interp]),
            "_weights4": np.array(self.weights[:4]),
            # A piece is near the target when the path left after its middle,
            # length * remaining, is within the radius: length <= radius / remaining
            # (remaining > 0), one comparison.
            "_near_length_m": self.shared_target_radius_m / (1.0 - (np.arange(p) + 0.5) / p),
            # (2, U, 1): L / vmax, L / vmin (the time window) in one product.
            "_inv_speeds": np.stack([1.0 / self.vmax_mps, 1.0 / self.vmin_mps])[:, :, None],
        }
        # Scalars: whether the turn term and the holds do anything (skipped if not).
        object.__setattr__(self, "_turns", bool(np.any(self.turn_radius_m > 0.0)))
        object.__setattr__(self, "_holds", bool(np.any(self.hold_s > 0.0)))
        for name, value in derived.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        # Threat feature arrays by size, reused by every evaluation of that size
        # (their constant row is set once). Per objective: an objective is one run's.
        object.__setattr__(self, "_feature_buffers", {})
        object.__setattr__(self, "_closest_memo", [])
        # T* of the last reference fleet scored against (coop): where the UAVs that
        # hold are at each moment depends on it (0: not known yet, no holds modelled).
        object.__setattr__(self, "_t_star", [0.0])

    def _references_closest(self, ref_track: np.ndarray) -> np.ndarray:
        """`references_closest_m(ref_track)` (U, U), remembered for the last
        reference tracks (3, U, P+1): an optimizer scores against the same alphas
        until one of them changes (a third of the iterations on Case 1)."""
        memo = self._closest_memo
        if memo and memo[0].shape == ref_track.shape and (memo[0] == ref_track).all():
            return memo[1]
        between = references_closest_m(ref_track)
        self._closest_memo[:] = [ref_track.copy(), between]
        return between

    def _features(self, size: int) -> np.ndarray:
        """The (6, size) threat feature buffer, its constant row set (reused: the
        caller overwrites the other rows)."""
        buf = self._feature_buffers.get(size)
        if buf is None:
            if len(self._feature_buffers) >= 8:  # an outside caller varying its batch
                self._feature_buffers.clear()
            buf = self.threat_field.feature_buffer(size)
            self._feature_buffers[size] = buf
        return buf

    @classmethod
    def from_scenario(cls, scenario: Scenario, waypoints: int | None = None,
                      samples_per_segment: int = SAMPLES_PER_SEGMENT) -> FleetObjective:
        enc = PathEncoding.from_scenario(scenario, waypoints)
        terrain = terrain_for(scenario)
        limits = scenario.limits
        w = scenario.planner.weights
        safe = np.array([max(u.safe_height_m, limits.min_clearance_m, MIN_SAFE_HEIGHT_M)
                         for u in scenario.fleet])
        speeds = np.array([u.speed_mps for u in scenario.fleet], dtype=np.float64)
        d = enc.targets - enc.starts
        straight = np.sqrt((1000.0 * d[:, 0]) ** 2 + (1000.0 * d[:, 1]) ** 2 + d[:, 2] ** 2)
        m = samples_per_segment
        k = enc.waypoints
        # Vertical margin per sample: the safe height, ramping up from 0 over the
        # takeoff segment (the start is on the ground) and down over the last one to
        # half the target's own height above the terrain when that is lower.
        f = np.arange(1, m + 1, dtype=np.float64) / m
        target_agl = enc.targets[:, 2] - terrain.height(enc.targets[:, 0], enc.targets[:, 1])
        end_margin = np.clip(0.5 * target_agl, 0.0, safe)
        margin = np.repeat(safe[:, None, None], k + 1, axis=1) * np.ones((1, 1, m))
        margin[:, 0, :] = safe[:, None] * f[None, :]
        if k >= 1:
            margin[:, -1, :] = safe[:, None] + (end_margin - safe)[:, None] * f[None, :]
        margin = margin.reshape(len(safe), 1, (k + 1) * m)
        tgt = enc.targets.copy()
        tgt[:, :2] *= 1000.0
        shares = np.linalg.norm(tgt[:, None] - tgt[None], axis=2) <= limits.shared_target_radius_m
        radius = np.array([float(turn_radius_m(v, bank)) for v, bank in
                           zip(speeds[:, 1], scenario.bank_limits_deg(), strict=True)])
        if scenario.planner.coop == "hold-aware":
            hold = np.minimum(np.array(scenario.hold_limits_s(), dtype=np.float64),
                              OPEN_WINDOW_S)[:, None]
        else:  # the windows as printed: [L / vmax, L / vmin]
            hold = np.zeros((len(safe), 1))
        profile = profile_for(scenario.mission.vehicle_type)
        lo_alt, hi_alt = profile.takeoff_alt_range_m
        run = np.array([profile.takeoff(float(np.clip(h + TAKEOFF_MARGIN_M, lo_alt, hi_alt)))[1]
                        for h in safe])
        for arr in (safe, speeds, straight, margin, shares, radius, hold, run):
            arr.setflags(write=False)
        return cls(
            encoding=enc, terrain=terrain, threat_field=threat_field_for(terrain),
            weights=(w.fuel, w.angle, w.height, w.threat, w.coop),
            safe_height_m=safe, vmin_mps=speeds[:, 0].copy(), vmax_mps=speeds[:, 1].copy(),
            straight_m=straight,
            max_climb_rad=math.radians(limits.max_climb_deg),
            max_dive_rad=math.radians(limits.max_dive_deg),
            samples_per_segment=m, margin_m=margin,
            min_clearance_m=limits.min_clearance_m, min_separation_m=limits.min_separation_m,
            shared_target_radius_m=limits.shared_target_radius_m, shares_target=shares,
            separation_pieces=max(SEPARATION_PIECES, 3 * (k + 1)),
            turn_radius_m=radius, hold_s=hold, hold_run_m=run,
            airspace=airspace_for(scenario),
        )

    # -- shapes -------------------------------------------------------------------
    @property
    def uavs(self) -> int:
        return self.encoding.starts.shape[0]

    @property
    def dim(self) -> int:
        return self.encoding.dim

    @property
    def lower(self) -> np.ndarray:
        return self.encoding.lower

    @property
    def upper(self) -> np.ndarray:
        return self.encoding.upper

    @property
    def lower_flat(self) -> np.ndarray:
        """(U*D,) bounds of a whole-fleet decision vector (UAV after UAV)."""
        return self.encoding.lower.reshape(-1)

    @property
    def upper_flat(self) -> np.ndarray:
        return self.encoding.upper.reshape(-1)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """X (U, N, D) -> paths (U, N, K+2, 3) `[x_km, y_km, z_m]`."""
        return self.encoding.decode(x)

    # -- the terms ------------------------------------------------------------------
    def path_costs(self, x: np.ndarray) -> PathCosts:
        """The per-path terms for decision vectors X (U, N, D) (clipped by the caller)."""
        return self.path_costs_m(*self.encoding.decode_m(x))

    def path_costs_of(self, paths: np.ndarray) -> PathCosts:
        """The per-path terms for paths (U, N, K+2, 3) `[x_km, y_km, z_m]`."""
        p = np.moveaxis(np.asarray(paths, dtype=np.float64), -1, 0).copy()
        p[:2] *= 1000.0
        return self.path_costs_m(p)

    def path_costs_m(self, p: np.ndarray, terrain_m: np.ndarray | None = None) -> PathCosts:
        """The per-path terms for paths p (3, U, N, K+2): x, y, z in m; terrain_m
        (U, N, K) the terrain height under P1..PK if known."""
        _, u, n, _ = p.shape
        m = self.samples_per_segment
        seg = p[..., 1:] - p[..., :-1]  # (3, U, N, K+1)
        sq = seg * seg
        ground2 = sq[0] + sq[1]
        ground_m = np.sqrt(ground2)
        seg_len = np.sqrt(ground2 + sq[2])
        terms = np.empty((TERM_ROWS, u, n))
        length_m = terms[5]
        seg_len.sum(axis=-1, out=length_m)

        terms[0] = fuel_cost(length_m, self.straight_m)
        terms[1] = angle_cost(np.arctan2(seg[2], ground_m), self.max_climb_rad,
                              self.max_dive_rad)
        if terrain_m is None:
            terrain_m = self.encoding.ground.height_of_m(p[0, :, :, 1:-1], p[1, :, :, 1:-1])
        h = p[2, :, :, 1:-1] - terrain_m
        terms[2] = height_cost(h, self.safe_height_m, self.min_clearance_m)

        # Samples = vertices (.., K+2) @ interpolation matrix (K+2, S): one matrix
        # product each, x and y written in km straight into the threat features.
        s = self._interp_km.shape[1]
        field = self.threat_field
        feats = self._features(u * n * s)
        # x, y in km and z in m written straight into the feature rows 2, 3, 4.
        np.matmul(p.reshape(3, u * n, -1), self._interp_xyz,
                  out=feats[2:5].reshape(3, u * n, s))
        z_eff = feats[4].reshape(u, n, s)
        z_eff -= self.margin_m
        np.maximum(z_eff, field.z_floor_m, out=z_eff)
        # Each of a segment's m samples weighs its ground length / m; the
        # normalisation by d_Tmin^2 folded into that weight.
        d_tmin = field.d_tmin_km
        ds_km = np.multiply(ground_m.reshape(-1), 0.001 / m / (d_tmin * d_tmin))
        terms[3] = field.penetration_of_features(feats, ds_km, u * n, s, m).reshape(u, n)

        np.matmul(self._weights4, terms[:4].reshape(4, u * n), out=terms[4].reshape(u * n))
        if self._turns:
            terms[8] = turn_cost(seg[0], seg[1], ground_m, self.turn_radius_m)
            terms[4] += self.weights[1] * terms[8]
        else:
            terms[8] = 0.0
        if self.airspace:
            terms[4] += airspace_cost(self.airspace, feats[2], feats[3],
                                      (p[2].reshape(u * n, -1) @ self._interp).reshape(-1),
                                      ds_km, u * n, m).reshape(u, n)
        np.multiply(length_m, self._inv_speeds, out=terms[6:8])
        if self._holds:
            terms[7] += self.hold_s
        t_star = self._t_star[0]
        if self._holds and t_star > 0.0:
            # A UAV that must lose time holds at the end of its takeoff climb (E, the
            # takeoff run along the first leg) for T* - L / vmin, then flies at vmin:
            # at equal time steps it is at equal fractions of its path with the hold
            # put in at E as a segment of length vmin * hold that goes nowhere
            # (docs/model.md "Holds").
            held = np.multiply(self.vmin_mps[:, None], np.minimum(
                t_star - length_m / self.vmin_mps[:, None], self.hold_s))
            np.maximum(held, 0.0, out=held)
            f = np.minimum(self.hold_run_m[:, None] / np.maximum(ground_m[..., 0], 1e-9),
                           HOLD_RUN_MAX_FRACTION)  # (U, N)
            end = p[..., :1] + f[..., None] * (p[..., 1:2] - p[..., :1])
            first = f * seg_len[..., 0]
            track = arc_resample(
                np.concatenate([p[..., :1], end, end, p[..., 1:]], axis=-1),
                np.concatenate([first[..., None], held[..., None],
                                (seg_len[..., 0] - first)[..., None], seg_len[..., 1:]],
                               axis=-1),
                self.separation_pieces)
            flown = length_m + held
        else:
            track = arc_resample(p, seg_len, self.separation_pieces)
            flown = length_m
        # A piece is near the target when the path left after its middle is within
        # the radius (the distance along the path bounds the straight one).
        near_end = flown[:, :, None] <= self._near_length_m
        return PathCosts(terms, track, near_end)

    def coop(self, costs: PathCosts, reference: PathCosts | None = None,
             ref_index: np.ndarray | None = None) -> np.ndarray:
        """k5 * J_coop (U, N) of the candidates in `costs`.

        reference + ref_index (U,): score against path ref_index[j] of `reference`
        for every other UAV j; neither: column n of `costs` is one fleet.
        The time part is eq. (11)-(12); the spatial part the separation term
        (costs/coop.py).
        """
        if reference is None:
            timing = coop_cost(costs.lo_s, costs.hi_s)
            ref_track = costs.track.transpose(0, 2, 1, 3)[:, None]
            ref_near = costs.near_end.transpose(1, 0, 2)[None]
        else:
            if ref_index is None:  # column 0: basic slices, no gathers (hot loop)
                terms, track, near = (reference.terms[:, :, 0], reference.track[:, :, 0],
                                      reference.near_end[:, 0])
            else:
                idx = np.arange(self.uavs)
                terms, track, near = (reference.terms[:, idx, ref_index],
                                      reference.track[:, idx, ref_index],
                                      reference.near_end[idx, ref_index])
            if self._holds:  # T* of this reference fleet, for the next tracks
                self._t_star[0] = float(terms[6].max())
            timing = coop_cost(costs.lo_s, costs.hi_s, terms[6], terms[7])
            if self.uavs >= SWEEP_MIN_UAVS:
                timing += separation_swept(costs.track, costs.near_end, track, near,
                                           self.shares_target, self.min_separation_m)
                return timing
            timing += separation_against(costs.track, costs.near_end, track, near,
                                         self.shares_target, self.min_separation_m,
                                         self._references_closest(track))
            return timing
        if self.uavs >= SWEEP_MIN_UAVS:
            spatial = separation_swept(costs.track, costs.near_end, None, None,
                                       self.shares_target, self.min_separation_m,
                                       fleet_columns=True)
        else:
            spatial = separation_cost(costs.track, costs.near_end, ref_track, ref_near,
                                      self.shares_target, self.min_separation_m)
        return timing + spatial

    def total(self, costs: PathCosts, coop: np.ndarray) -> np.ndarray:
        """J of eq. (4), (U, N)."""
        return costs.base + self.weights[4] * coop

    # -- for outside optimizers -----------------------------------------------------
    def evaluate(self, x: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
        """Per-UAV costs J (U, N) of X (U, N, D).

        reference (U, D): the other UAVs' paths the cooperation term is scored
        against (e.g. the current alphas); None: column n of X is one fleet.
        X is clipped into the bounds (a copy; the input is not changed).
        """
        x = self.encoding.clip(np.array(x, dtype=np.float64))
        costs = self.path_costs(x)
        if reference is None:
            return self.total(costs, self.coop(costs))
        ref = self.encoding.clip(np.array(reference, dtype=np.float64)[:, None, :])
        ref_costs = self.path_costs(ref)
        return self.total(costs, self.coop(costs, ref_costs))

    def evaluate_flat(self, z: np.ndarray) -> np.ndarray:
        """Fleet cost (P,) of whole-fleet candidates Z (P, U*D): the sum over the UAVs
        of J, the cooperation term among the UAVs of the same candidate."""
        z = np.atleast_2d(np.asarray(z, dtype=np.float64))
        x = z.reshape(z.shape[0], self.uavs, self.dim).transpose(1, 0, 2)
        return self.evaluate(x).sum(axis=0)
