"""The swept separation term (costs/sweep.py) equals the dense `separation_cost`."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.costs.coop import separation_cost
from gcs_planner.costs.sweep import separation_swept, swept_pairs


def _traffic(u: int, n: int, p: int, seed: int):
    """Random walks of U UAVs in a 3 km square: many pairs come within D somewhere."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 3_000, (3, u, 1, 1))
    start[2] = rng.uniform(100, 400, (u, 1, 1))
    base = start + np.cumsum(rng.normal(0, 400, (3, u, 1, p + 1)), axis=-1)
    base[2] = start[2] + np.cumsum(rng.normal(0, 20, (u, 1, p + 1)), axis=-1)
    track = base + rng.normal(0, 150, (3, u, n, p + 1))
    near = rng.random((u, n, p)) < 0.2
    shares = rng.random((u, u)) < 0.3
    shares = shares | shares.T
    return rng, base[:, :, 0], track, near, shares


@pytest.mark.parametrize("u,n,p,chunk,seed", [(12, 5, 32, 3, 1), (30, 4, 33, 4, 2),
                                              (7, 6, 10, 1, 3), (20, 3, 48, 5, 4),
                                              (40, 9, 33, 1, 8), (9, 25, 12, 1, 9)])
def test_swept_equals_dense_against_references(u, n, p, chunk, seed):
    rng, ref, track, near, shares = _traffic(u, n, p, seed)
    ref_near = rng.random((u, p)) < 0.2
    dense = separation_cost(track, near, ref[:, None, None], ref_near[None, None], shares, 100.0)
    swept = separation_swept(track, near, ref, ref_near, shares, 100.0, chunk=chunk)
    assert (dense > 0).sum() >= u // 2  # the case is not trivial
    np.testing.assert_allclose(swept, dense, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("u,n,p,chunk,seed", [(12, 5, 32, 3, 5), (25, 4, 33, 2, 6)])
def test_swept_equals_dense_within_fleet_columns(u, n, p, chunk, seed):
    _, _, track, near, shares = _traffic(u, n, p, seed)
    dense = separation_cost(track, near, track.transpose(0, 2, 1, 3)[:, None],
                            near.transpose(1, 0, 2)[None], shares, 100.0)
    swept = separation_swept(track, near, None, None, shares, 100.0, fleet_columns=True,
                             chunk=chunk)
    assert (dense > 0).sum() >= u // 2
    np.testing.assert_allclose(swept, dense, rtol=1e-12, atol=1e-12)


def _formation(u: int, n: int, p: int, seed: int, against: int = 0):
    """U UAVs on parallel lanes 200 m apart flying east at one speed (the first
    `against` of them west), candidates scattered around their lane: the moving frame
    shrinks the pieces to the scatter, a fixed frame would not."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, p + 1)
    x = np.broadcast_to(60_000.0 * s, (u, p + 1)).copy()
    x[:against] = x[:against, ::-1]
    base = np.stack([x, np.broadcast_to(200.0 * np.arange(u)[:, None], (u, p + 1)),
                     np.full((u, p + 1), 300.0)])
    track = base[:, :, None] + rng.normal(0, 120, (3, u, n, p + 1)) * [[[[1.0]]], [[[1.0]]],
                                                                        [[[0.2]]]]
    near = rng.random((u, n, p)) < 0.1
    shares = np.zeros((u, u), dtype=bool)
    return base, track, near, shares, rng.random((u, p)) < 0.1


@pytest.mark.parametrize("against", [0, 3])
def test_swept_equals_dense_in_formation(against):
    ref, track, near, shares, ref_near = _formation(24, 10, 33, 12, against)
    dense = separation_cost(track, near, ref[:, None, None], ref_near[None, None], shares, 100.0)
    swept = separation_swept(track, near, ref, ref_near, shares, 100.0)
    assert (dense > 0).sum() >= 24  # neighbours 200 m apart: many pieces within D
    np.testing.assert_allclose(swept, dense, rtol=1e-12, atol=1e-12)
    columns = separation_swept(track, near, None, None, shares, 100.0, fleet_columns=True)
    np.testing.assert_allclose(
        columns, separation_cost(track, near, track.transpose(0, 2, 1, 3)[:, None],
                                 near.transpose(1, 0, 2)[None], shares, 100.0),
        rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("groups,seed", [(1, 20), (3, 21), (1, 22)])
def test_swept_pairs_are_exactly_the_boxes_within_reach(groups, seed):
    """The grid finds every pair of boxes closer than D on all axes, each once, and
    no other (a UAV never with itself); wide and degenerate boxes included."""
    rng = np.random.default_rng(seed)
    c, r, q, u, reach = 5, 300, 60, 20, 150.0
    centre = rng.uniform(0, 8_000, (3, c, r))
    size = rng.exponential(150.0, (3, c, r)) * (rng.random((1, c, r)) < 0.9)
    size[:, :, :5] = 4_000.0  # a few very wide boxes
    cand_lo, cand_hi = centre - size, centre + size
    rcentre = rng.uniform(0, 8_000, (3, c, q))
    rsize = rng.exponential(300.0, (3, c, q))
    rsize[:, 0, :] = 0.0  # points
    ref_lo, ref_hi = rcentre - rsize, rcentre + rsize
    cand_group = rng.integers(0, groups, r)
    ref_group = np.sort(rng.integers(0, groups, q))
    cand_uav, ref_uav = rng.integers(0, u, r), rng.integers(0, u, q)
    if groups == 1:
        ref_uav = np.arange(q) % u  # one reference per UAV and more
    i, j, k = swept_pairs(cand_lo, cand_hi, cand_group, cand_uav, ref_lo, ref_hi, ref_group,
                          ref_uav, groups, reach)
    gap = np.maximum(cand_lo[:, :, :, None] - ref_hi[:, :, None, :],
                     ref_lo[:, :, None, :] - cand_hi[:, :, :, None]).max(axis=0)  # (C, R, Q)
    want = ((gap < reach) & (cand_group[:, None] == ref_group[None, :])
            & (cand_uav[:, None] != ref_uav[None, :]))
    kk, ii, jj = want.nonzero()
    found = sorted(zip(k.tolist(), i.tolist(), j.tolist(), strict=True))
    assert len(found) == len(set(found))  # each pair once
    assert found == sorted(zip(kk.tolist(), ii.tolist(), jj.tolist(), strict=True))
    assert len(found) > 100


def test_far_apart_fleets_cost_nothing_and_one_uav_is_free():
    _, ref, track, near, shares = _traffic(5, 3, 20, 7)
    track = track.copy()
    track[0] += np.arange(5)[:, None, None] * 1e6  # 1000 km apart
    ref = track[:, :, 0]
    out = separation_swept(track, near, ref, near[:, 0], shares, 100.0)
    assert not out.any()
    assert not separation_swept(track[:, :1], near[:1], ref[:, :1], near[:1, 0], shares[:1, :1],
                                100.0).any()


def test_pair_bounds_never_exceed_the_exact_separation():
    from gcs_planner.pair_bounds import separation_lower_bounds
    from gcs_planner.result import FlightTrack
    from gcs_planner.verification import pair_separation

    rng = np.random.default_rng(11)
    tracks = []
    for k in range(12):
        m = int(rng.integers(3, 9))
        pts = np.cumsum(rng.normal(0, 1.5, (m, 3)), axis=0) + [rng.uniform(0, 6),
                                                                rng.uniform(0, 6), 0]
        pts[:, 2] = 200 + np.abs(pts[:, 2]) * 30
        t0 = rng.uniform(0, 100)
        times = t0 + np.cumsum(rng.uniform(5, 60, m)) - 5
        tracks.append(FlightTrack(uav_id=f"u{k}", points_km=pts.tolist(),
                                  times_s=times.tolist()))
    m_pts = [np.asarray(t.points_km) * [1000.0, 1000.0, 1.0] for t in tracks]
    bounds = separation_lower_bounds(m_pts, [np.asarray(t.times_s) for t in tracks],
                                     window_s=7.0)
    compared = 0
    for i in range(12):
        for j in range(i + 1, 12):
            found = pair_separation(tracks[i], tracks[j], shared_radius_m=0.0)
            if found is None:
                continue
            compared += 1
            assert bounds[i, j] <= found[0] + 1e-6
            assert bounds[i, j] == bounds[j, i]
    assert compared > 20
    assert (bounds[np.isfinite(bounds)] > 0).any()  # the bound is not trivially 0


def test_bundled_50_uav_scenario_plans_with_the_swept_term():
    from pathlib import Path

    from gcs_planner.objective import SWEEP_MIN_UAVS, FleetObjective
    from gcs_planner.planner import solve
    from gcs_planner.scenario import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[2] / "scenarios"
                             / "fleet-50-lanes.json")
    assert len(scenario.fleet) == 50 >= SWEEP_MIN_UAVS
    short = scenario.model_copy(update={"planner": scenario.planner.model_copy(
        update={"iterations": 4, "population": 6})})
    a = solve(short, algorithm="mp-cgwo", seed=3)
    b = solve(short, algorithm="mp-cgwo", seed=3)
    assert a.cost == b.cost and len(a.uavs) == 50  # deterministic
    # The objective's swept term equals the dense one on this fleet's candidates.
    obj = FleetObjective.from_scenario(short)
    rng = np.random.default_rng(0)
    lo, hi = obj.lower[:, None], obj.upper[:, None]
    x = lo + (hi - lo) * rng.random((50, 3, obj.dim))
    costs = obj.path_costs(x)
    dense = separation_cost(costs.track, costs.near_end,
                            costs.track.transpose(0, 2, 1, 3)[:, None],
                            costs.near_end.transpose(1, 0, 2)[None], obj.shares_target,
                            obj.min_separation_m)
    swept = separation_swept(costs.track, costs.near_end, None, None, obj.shares_target,
                             obj.min_separation_m, fleet_columns=True)
    assert dense.sum() > 0
    np.testing.assert_allclose(swept, dense, rtol=1e-12, atol=1e-12)


def test_pair_bounds_see_a_trail_at_its_spacing():
    """UAVs in trail on one line, 300 m apart at one speed: boxes of a fixed frame
    (1 km of flight a window) overlap, the moving frame's are 300 m apart."""
    from gcs_planner.pair_bounds import separation_lower_bounds
    from gcs_planner.result import FlightTrack
    from gcs_planner.verification import pair_separation

    tracks = []
    for k in range(4):
        x0 = 1.0 + 0.3 * k
        pts = [[x0, 5.0, 200.0], [x0 + 20.0, 5.0 + 0.01 * k, 200.0], [x0 + 40.0, 5.0, 200.0]]
        tracks.append(FlightTrack(uav_id=f"u{k}", points_km=pts, times_s=[0.0, 400.0, 800.0]))
    m_pts = [np.asarray(t.points_km) * [1000.0, 1000.0, 1.0] for t in tracks]
    bounds = separation_lower_bounds(m_pts, [np.asarray(t.times_s) for t in tracks])
    for i in range(4):
        for j in range(i + 1, 4):
            exact = pair_separation(tracks[i], tracks[j], shared_radius_m=0.0)[0]
            assert 0.9 * exact <= bounds[i, j] <= exact + 1e-6
    assert bounds[0, 1] > 250.0


def test_a_small_limit_over_a_wide_field_keeps_the_grid_bounded():
    """1 m separation (D = 1.5 m) over 200 km: the grid's bands and cells are capped,
    the values still the dense form's."""
    rng = np.random.default_rng(30)
    u, n, p = 16, 6, 20
    start = rng.uniform(0, 200_000, (3, u, 1, 1))
    start[2] = 300.0
    track = start + np.cumsum(rng.normal(0, 2.0, (3, u, n, p + 1)), axis=-1)
    track[:, 1::2] = track[:, 0:-1:2] + rng.normal(0, 1.0, (3, u // 2, n, p + 1))  # pairs
    near = np.zeros((u, n, p), dtype=bool)
    shares = np.zeros((u, u), dtype=bool)
    ref = track[:, :, 0]
    dense = separation_cost(track, near, ref[:, None, None], near[None, None, :, 0], shares, 1.0)
    swept = separation_swept(track, near, ref, near[:, 0], shares, 1.0)
    assert (dense > 0).sum() >= u // 2
    np.testing.assert_allclose(swept, dense, rtol=1e-12, atol=1e-12)
    columns = separation_swept(track, near, None, None, shares, 1.0, fleet_columns=True)
    np.testing.assert_allclose(
        columns, separation_cost(track, near, track.transpose(0, 2, 1, 3)[:, None],
                                 near.transpose(1, 0, 2)[None], shares, 1.0),
        rtol=1e-12, atol=1e-12)
