"""The separation term for large fleets: pairs found by sort-and-sweep on space-time
boxes instead of comparing every candidate with every other UAV.

The tracks are compared at equal arc-length fractions, i.e. at the same moments
(costs/coop.py). Cut the P pieces into chunks of SWEEP_CHUNK pieces: during chunk c a
UAV stays inside the axis-aligned box of its chunk-c points (it moves linearly on each
piece). Two UAVs can come closer than D during chunk c only if their chunk-c boxes are
closer than D on every axis.

The boxes are taken in a frame that moves with the fleet (per chunk, the mean motion
of the reference tracks over the chunk): the relative position of two UAVs at one
moment does not depend on the frame, but a fleet flying one way at one speed, seen
from that frame, sweeps boxes of its deviations from the common motion, not of the
whole chunk's flight (a 3 km piece along the lanes becomes a box tens of m long).

Finding the boxes within D (`swept_pairs`): per chunk a uniform grid over the two
horizontal axes. Along the `sweep` axis (the one on which the reference boxes are the
most apart for their widths) a reference sits in the cell of its low side; along the
other, the `band` axis, in every band its box reaches, widened by D and by a
candidate's usual width. A candidate box looks in one band and in the run of sweep
cells its box reaches (widened by D and the widest reference): a contiguous run of the
references sorted by cell, found by two look-ups (no search), holding every reference
that may be within D once; its own UAV's reference is skipped in the run, then the
boxes are compared axis by axis.

Against one reference per UAV (the alphas, the optimizers' hot loop: `_pairs_by_pack`)
the grid runs on the packs instead, one box per UAV's N candidates and piece (the
union of their boxes: U queries a piece, not U*N), and each (pack, reference, piece)
found is checked for the pack's N candidates at once, on contiguous arrays.

Only the pieces of the pairs left are scored, with the closed form of
`separation_cost` on the tracks themselves (not the moving frame), so the values are
those of `separation_cost` (tested), and the work grows with the pairs that are near
each other at the same time, not with the square of the fleet.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.costs.coop import SEPARATION_MARGIN, SEPARATION_WEIGHT

# Pieces per space-time box: shorter chunks give tighter boxes and more of them.
SWEEP_CHUNK = 1
# A candidate box up to BAND_WIDE x the mean width (along the band axis) looks in one
# band; a wider one among every reference of its sweep cells.
BAND_WIDE = 2.0
# Grid sizes: bands per chunk and sweep cells per block at most (a fleet spread far
# wider than D keeps a bounded table), all cells per reference box at most.
MAX_BANDS = 256
CELLS_PER_BLOCK = 4096
MAX_CELLS_PER_REF = 64
# Box comparisons use a reach this much wider: rounding in the moving frame must never
# drop a pair that costs (the pairs kept get the exact closed form).
REACH_SLACK_M = 1e-6
# Candidate-box tests per block of the pack check (memory bound).
PACK_TESTS = 1 << 18


def _padded(track: np.ndarray, chunk: int) -> tuple[np.ndarray, int]:
    """track (3, R, P+1) with its last point repeated up to C * chunk + 1 points."""
    m = track.shape[-1]
    c = -(-(m - 1) // chunk)
    pad = c * chunk + 1 - m
    if pad:
        track = np.concatenate([track, np.repeat(track[..., -1:], pad, axis=-1)], axis=-1)
    return track, c


def fleet_motion(ref_track: np.ndarray, chunk: int) -> np.ndarray:
    """(3, C) mean motion of the reference rows ref_track (3, Q, P+1) over each chunk:
    the velocity (per chunk) of the frame the boxes are taken in."""
    track, c = _padded(ref_track, chunk)
    ends = track[..., ::chunk]
    return (ends[..., 1:] - ends[..., :-1]).mean(axis=1)


def _chunk_boxes(track: np.ndarray, chunk: int, motion: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of rows of tracks (3, R, P+1) in the moving frame: lo, hi (3, C, R), chunk
    c spanning the points c*chunk .. (c+1)*chunk (the last chunk shorter). The frame
    moves by motion[:, c] (3, C) over chunk c, its origin at the chunk's middle moment:
    a point at local fraction t of its chunk is shifted by (0.5 - t) * motion."""
    if chunk == 1:  # one piece a box: the box of its two ends (no reduction)
        pts = track.transpose(0, 2, 1).copy()  # (3, P+1, R), contiguous: so are the boxes
        half = 0.5 * motion[:, :, None]
        a = pts[:, :-1] + half
        b = pts[:, 1:] - half
        return np.minimum(a, b), np.maximum(a, b, out=b)
    track, c = _padded(track, chunk)
    r = track.shape[1]
    pts = track[..., :-1].reshape(3, r, c, chunk).transpose(0, 2, 1, 3)  # (3, C, R, chunk)
    shift = (0.5 - np.arange(chunk) / chunk)[None, None, :] * motion[:, :, None]  # (3, C, k)
    starts = pts + shift[:, :, None, :]
    ends = track[..., chunk::chunk].transpose(0, 2, 1) - 0.5 * motion[:, :, None]
    lo = np.minimum(starts.min(axis=-1), ends)
    hi = np.maximum(starts.max(axis=-1), ends)
    return lo, hi


def _floor_cells(values: np.ndarray, origin: np.ndarray, inv_size: np.ndarray) -> np.ndarray:
    """Cell numbers (C, K) of values (C, K) on per-chunk grids (origin, 1 / size: (C,))."""
    return np.floor((values - origin[:, None]) * inv_size[:, None]).astype(np.intp)


def swept_pairs(cand_lo: np.ndarray, cand_hi: np.ndarray, cand_group: np.ndarray,
                cand_uav: np.ndarray, ref_lo: np.ndarray, ref_hi: np.ndarray,
                ref_group: np.ndarray, ref_uav: np.ndarray, groups: int, reach: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(candidate row, reference row, chunk) of every candidate box and reference box
    of the same group and of different UAVs that are closer than `reach` on all three
    axes.

    cand_lo, cand_hi (3, C, R); ref_lo, ref_hi (3, C, Q); cand_group (R,), ref_group
    (Q,): which rows may meet (candidate group g against references of group g), ids
    0..groups-1; cand_uav (R,), ref_uav (Q,): the UAV of each row (a UAV is not
    compared with itself).

    Per (group, chunk) a uniform grid over the two horizontal axes: along the `sweep`
    axis (the one on which the reference boxes are the most apart for their widths)
    a reference sits in the cell of its low side, along the other, the `band` axis,
    in every band its box reaches, widened by D and by a candidate's usual width. A
    candidate box looks in the band of its low side (a candidate wider than the
    widening: in an extra band holding every reference) and in the run of sweep cells
    its box reaches, widened by D and the widest reference box: one contiguous run of
    references sorted by cell, found with two look-ups (no search), that holds every
    reference that may be within D, each once. Its own UAV's reference is skipped in
    the run (by its position, when a UAV has one reference; else dropped by id), then
    the boxes are compared axis by axis.
    """
    _, c, r = cand_lo.shape
    q = ref_lo.shape[2]
    chunks = np.arange(c)
    reach_t = reach + REACH_SLACK_M
    widths = ref_hi[:2] - ref_lo[:2]  # (2, C, Q)
    spread = ref_hi[:2].max(axis=2) - ref_lo[:2].min(axis=2)
    covered = 2.0 * widths.mean(axis=2) + 2.0 * reach + widths.max(axis=2)
    axis = (spread[1] * covered[0] > spread[0] * covered[1]).astype(np.intp)  # (C,)
    band = 1 - axis
    cs_lo, cs_hi = cand_lo[axis, chunks], cand_hi[axis, chunks]  # (C, R)
    cb_lo, cb_hi = cand_lo[band, chunks], cand_hi[band, chunks]
    rs_lo, rs_hi = ref_lo[axis, chunks], ref_hi[axis, chunks]  # (C, Q)
    rb_lo, rb_hi = ref_lo[band, chunks], ref_hi[band, chunks]
    # Bands: references widened by D and by BAND_WIDE x a candidate's mean width.
    cand_w = cb_hi - cb_lo
    widen = BAND_WIDE * cand_w.mean(axis=1)  # (C,)
    reach_lo = rb_lo - (reach_t + widen)[:, None]
    band0 = reach_lo.min(axis=1)
    band_size = np.maximum(widen + 2.0 * reach_t + (rb_hi - rb_lo).mean(axis=1) + 1e-3,
                           ((rb_hi.max(axis=1) + reach_t) - band0) / MAX_BANDS)
    inv_band = 1.0 / band_size
    ref_band_lo = _floor_cells(reach_lo, band0, inv_band)
    ref_band_hi = _floor_cells(rb_hi + reach_t, band0, inv_band)
    bands = ref_band_hi.max(axis=1) + 2  # (C,): the last band holds every reference
    # Sweep cells: references by their low side.
    sweep_w = (rs_hi - rs_lo).max(axis=1)  # (C,)
    sweep0 = rs_lo.min(axis=1)
    extent = rs_lo.max(axis=1) - sweep0
    cell = 2.0 * reach_t + (rs_hi - rs_lo).mean(axis=1) + 1e-3
    # At most CELLS_PER_BLOCK cells a block, and all blocks' cells at most
    # MAX_CELLS_PER_REF per reference box (the run's look-up table stays small).
    cell = np.maximum(cell, extent / CELLS_PER_BLOCK)
    cells = np.floor(extent / cell).astype(np.intp) + 1
    total_cells = groups * int((bands * cells).sum())
    budget = MAX_CELLS_PER_REF * q * c
    if total_cells > budget:
        cell *= total_cells / budget
        cells = np.floor(extent / cell).astype(np.intp) + 1
    inv_cell = 1.0 / cell
    block_cells = bands * cells  # (C,)
    per_group = int(block_cells.sum())
    chunk_first = np.concatenate([[0], np.cumsum(block_cells)[:-1]])  # (C,)
    # Entries: one per (reference box, band); boxes flat (C, Q), band run, then the
    # band of every reference.
    per_box = (ref_band_hi - ref_band_lo + 2).reshape(-1)
    box = np.repeat(np.arange(c * q), per_box)
    ends = np.cumsum(per_box)
    entry_band = np.repeat(ref_band_lo.reshape(-1) - ends + per_box, per_box)
    entry_band += np.arange(box.size)
    entry_band[ends - 1] = np.repeat(bands - 1, q)
    box_chunk = np.repeat(chunks, q)  # (C*Q,)
    box_base = (np.tile(ref_group, c) * per_group + chunk_first[box_chunk]
                + _floor_cells(rs_lo, sweep0, inv_cell).reshape(-1))
    entry_chunk = box_chunk.take(box)
    entry_cell = box_base.take(box) + entry_band * cells.take(entry_chunk)
    order = np.argsort(entry_cell, kind="stable")
    sorted_box = box[order]
    starts = np.zeros(groups * per_group + 1, dtype=np.intp)
    np.cumsum(np.bincount(entry_cell, minlength=groups * per_group), out=starts[1:])
    # Queries: a candidate box's band and run of sweep cells.
    q_band = _floor_cells(cb_lo, band0, inv_band)
    nowhere = (q_band < 0) | (q_band >= (bands - 1)[:, None])
    wide = cand_w > widen[:, None]
    q_band = np.where(wide, (bands - 1)[:, None], q_band)
    nowhere &= ~wide
    run_lo = _floor_cells(cs_lo - reach_t - sweep_w[:, None], sweep0, inv_cell)
    run_hi = _floor_cells(cs_hi + reach_t, sweep0, inv_cell)
    last_cell = (cells - 1)[:, None]
    nowhere |= (run_hi < 0) | (run_lo > last_cell)
    np.clip(run_lo, 0, last_cell, out=run_lo)
    np.clip(run_hi, 0, last_cell, out=run_hi)
    q_band[nowhere] = 0
    base = (cand_group[None, :] * per_group + chunk_first[:, None]
            + q_band * cells[:, None])  # (C, R)
    first = starts.take(base + run_lo)
    last = starts.take(base + run_hi + 1)
    last[nowhere] = first[nowhere]
    # One reference per UAV (the alphas): its own is skipped by position.
    hole = groups == 1 and int(np.bincount(ref_uav).max()) == 1
    if hole:
        # Each block's entry of each UAV (at most one: a reference is in a band once).
        block_of = np.concatenate([[0], np.cumsum(bands)[:-1]])
        own = np.full((int(bands.sum()), int(ref_uav.max()) + 1), -1, dtype=np.intp)
        entry_block = block_of.take(entry_chunk) + entry_band
        own[entry_block[order], ref_uav.take(sorted_box % q)] = np.arange(sorted_box.size)
        own_pos = own[block_of[:, None] + q_band, cand_uav[None, :]]
        inside = (own_pos >= first) & (own_pos < last)
        last -= inside
        own_pos[~inside] = np.iinfo(np.intp).max
    counts = (last - first).reshape(-1)
    total = int(counts.sum())
    empty = np.zeros(0, dtype=np.intp)
    if total == 0:
        return empty, empty, empty
    query = np.repeat(np.arange(c * r), counts)  # flat (C, R) index of the candidate box
    pos = np.repeat(first.reshape(-1) - np.cumsum(counts) + counts, counts)
    pos += np.arange(total)
    if hole:
        pos += pos >= np.repeat(own_pos.reshape(-1), counts)
        ref_box = sorted_box.take(pos)  # flat (C, Q) index of the reference box
    else:
        ref_box = sorted_box.take(pos)
        keep = ref_uav.take(ref_box % q) != np.tile(cand_uav, c).take(query)
        query, ref_box = query[keep], ref_box[keep]
    # The boxes, one axis at a time on the pairs still left.
    for a_lo, a_hi, b_lo, b_hi in ((cs_lo, cs_hi, rs_lo, rs_hi), (cb_lo, cb_hi, rb_lo, rb_hi),
                                   (cand_lo[2], cand_hi[2], ref_lo[2], ref_hi[2])):
        ok = (a_lo.reshape(-1).take(query) - b_hi.reshape(-1).take(ref_box)) < reach_t
        ok &= (b_lo.reshape(-1).take(ref_box) - a_hi.reshape(-1).take(query)) < reach_t
        query, ref_box = query[ok], ref_box[ok]
    return query % r, ref_box % q, query // r


def _pairs_by_pack(track: np.ndarray, motion: np.ndarray, ref_lo: np.ndarray,
                   ref_hi: np.ndarray, reach: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`swept_pairs` of candidates against one reference per UAV, a piece a box, a
    UAV's N candidates (its pack) taken together: track (3, U, N, P+1) the candidates,
    motion (3, P) the frame's, ref_lo, ref_hi (3, P, U) the references' boxes.

    The sweep runs on the packs' boxes (per piece, the union of a pack's boxes: U
    queries a piece instead of U*N); each (pack, reference, piece) it finds is then
    checked for the pack's N candidates at once on the two horizontal axes, on
    contiguous rows of the piece's end points (the heights, almost never D apart within
    a pack, are left to the closed form). The same pairs as `swept_pairs` on the
    candidates' boxes, but for some the heights would have dropped.
    """
    _, u, n, m = track.shape
    reach_t = reach + REACH_SLACK_M
    # (3, N, (P+1)*U): candidate n of every pack at every point, point-major; the
    # per-triple figures broadcast along the long axis (numpy is slow along a short one).
    pts = track.transpose(0, 2, 3, 1).copy().reshape(3, n, m * u)
    half = 0.5 * motion  # (3, P)
    # A pack's box: the shift is the same for all its candidates, so the extremes of
    # the shifted ends are the shifted extremes of the ends.
    low = pts.min(axis=1).reshape(3, m, u)
    high = pts.max(axis=1).reshape(3, m, u)
    pack_lo = np.minimum(low[:, :-1] + half[:, :, None], low[:, 1:] - half[:, :, None])
    pack_hi = np.maximum(high[:, :-1] + half[:, :, None], high[:, 1:] - half[:, :, None])
    uavs = np.arange(u)
    none = np.zeros(u, dtype=np.intp)
    pi, pj, pk = swept_pairs(pack_lo, pack_hi, none, uavs, ref_lo, ref_hi, none, uavs, 1,
                             reach)
    if pi.size == 0:
        return pi, pj, pk
    start_col = pk * u + pi  # column of the pack's points at the piece's start
    ref_box = pk * u + pj
    found_t, found_m = [], []
    step = max(1, PACK_TESTS // n)  # bounded memory: PACK_TESTS candidate tests a block
    for first in range(0, pi.size, step):
        cols = start_col[first:first + step]
        boxes = ref_box[first:first + step]
        ok = None
        for ax in (0, 1):
            # The piece from a + s to b - s (a, b its ends, s the frame's shift)
            # reaches within D of the reference's [lo, hi]: the shift goes into the
            # per-triple thresholds (T,), compared along the long axis.
            shift = half[ax].take(pk[first:first + step])
            lo = ref_lo[ax].reshape(-1).take(boxes) - reach_t
            hi = ref_hi[ax].reshape(-1).take(boxes) + reach_t
            a = pts[ax].take(cols, axis=1)  # (N, T)
            b = pts[ax].take(cols + u, axis=1)
            hit = (a > lo - shift) | (b > lo + shift)
            hit &= (a < hi - shift) | (b < hi + shift)
            if ok is None:
                ok = hit
            else:
                ok &= hit
        found = np.flatnonzero(ok)
        k, t = np.divmod(found, ok.shape[1])
        found_t.append(t + first)
        found_m.append(k)
    t = np.concatenate(found_t)
    k = np.concatenate(found_m)
    return pi.take(t) * n + k, pj.take(t), pk.take(t)


def separation_swept(track: np.ndarray, near_end: np.ndarray, ref_track: np.ndarray,
                     ref_near_end: np.ndarray, shares_target: np.ndarray,
                     min_separation_m: float, *, fleet_columns: bool = False,
                     chunk: int = SWEEP_CHUNK) -> np.ndarray:
    """The separation term (U, N) of `separation_cost`, by sort-and-sweep.

    track (3, U, N, P+1), near_end (U, N, P): the candidates. Against references
    (fleet_columns False): ref_track (3, U, P+1), ref_near_end (U, P), one per UAV,
    candidate (i, n) scored against every UAV j != i. fleet_columns True: column n of
    the candidates is one fleet, (i, n) scored against (j, n); ref_* are ignored.
    """
    _, u, n, m = track.shape
    pieces = m - 1
    out = np.zeros((u, n))
    if u == 1 or min_separation_m <= 0.0:
        return out
    reach = SEPARATION_MARGIN * min_separation_m
    cand = track.reshape(3, u * n, m)
    cand_near = near_end.reshape(u * n, pieces)
    rows = np.arange(u * n)
    cand_uav = rows // n
    if fleet_columns:
        # References: row n * U + j is UAV j of fleet (column) n.
        ref = track.transpose(0, 2, 1, 3).reshape(3, n * u, m)
        ref_near = near_end.transpose(1, 0, 2).reshape(n * u, pieces)
        cand_group, ref_group, groups = rows % n, np.arange(n * u) // u, n
    else:
        ref, ref_near = ref_track, ref_near_end
        cand_group = np.zeros(u * n, dtype=np.intp)
        ref_group, groups = np.zeros(u, dtype=np.intp), 1
    ref_uav = np.arange(ref.shape[1]) % u
    motion = fleet_motion(ref, chunk)
    r_lo, r_hi = _chunk_boxes(ref, chunk, motion)
    if fleet_columns or chunk != 1:
        c_lo, c_hi = _chunk_boxes(cand, chunk, motion)
        i, j, k = swept_pairs(c_lo, c_hi, cand_group, cand_uav, r_lo, r_hi, ref_group,
                              ref_uav, groups, reach)
    else:
        i, j, k = _pairs_by_pack(track, motion, r_lo, r_hi, reach)
    if i.size == 0:
        return out
    # The pieces of each pair's chunk (the last chunk may have fewer), as flat
    # indices into the (rows * (P+1)) points and (rows * P) pieces (np.take gathers).
    if chunk == 1:
        ii, jj, pp = i, j, k
    else:
        p = k[:, None] * chunk + np.arange(chunk)[None, :]
        valid = p < pieces
        pp = p[valid]
        ii = np.broadcast_to(i[:, None], p.shape)[valid]
        jj = np.broadcast_to(j[:, None], p.shape)[valid]
    free = shares_target[cand_uav.take(ii), ref_uav.take(jj)]
    if free.any():
        free &= cand_near.reshape(-1).take(ii * pieces + pp)
        free &= ref_near.reshape(-1).take(jj * pieces + pp)
        ii, jj, pp = ii[~free], jj[~free], pp[~free]
    ci = ii * m + pp
    ri = jj * m + pp
    cand_flat = cand.reshape(3, -1)
    ref_flat = ref.reshape(3, -1)
    p0 = ref_flat.take(ri, axis=1)
    p0 -= cand_flat.take(ci, axis=1)
    d = ref_flat.take(ri + 1, axis=1)
    d -= cand_flat.take(ci + 1, axis=1)
    d -= p0
    dd = np.einsum("ih,ih->h", d, d)
    s = np.minimum(np.maximum(-np.einsum("ih,ih->h", p0, d) / np.maximum(dd, 1e-300), 0.0), 1.0)
    d *= s
    d += p0
    cost = np.maximum(1.0 - np.sqrt(np.einsum("ih,ih->h", d, d)) / reach, 0.0)
    cost *= SEPARATION_WEIGHT
    return np.bincount(ii, weights=cost, minlength=u * n).reshape(u, n)
