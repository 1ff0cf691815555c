"""The separation term for large fleets: pairs found by sort-and-sweep on space-time
boxes instead of comparing every candidate with every other UAV.

The tracks are compared at equal arc-length fractions, i.e. at the same moments
(costs/coop.py). Cut the P pieces into chunks of SWEEP_CHUNK pieces: during chunk c a
UAV stays inside the axis-aligned box of its chunk-c points (it moves linearly on each
piece). Two UAVs can come closer than D during chunk c only if their chunk-c boxes are
closer than D on every axis. Per chunk the reference boxes are sorted along the axis
on which they spread most; each candidate box finds the references within D on that
axis with two binary searches (a reference's box is at most the widest box long), then
the other two axes are checked. Only the pieces of the pairs left are scored, with the
closed form of `separation_cost`; the values are those of `separation_cost` (tested),
and the work grows with the pairs that are near each other at the same time, not with
the square of the fleet.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.costs.coop import SEPARATION_MARGIN, SEPARATION_WEIGHT

# Pieces per space-time box: shorter chunks give tighter boxes and more of them.
SWEEP_CHUNK = 1


def _chunk_boxes(track: np.ndarray, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of rows of tracks (3, R, P+1): lo, hi (3, R, C), chunk c spanning the
    points c*chunk .. (c+1)*chunk (the last chunk shorter)."""
    _, r, m = track.shape
    pieces = m - 1
    c = -(-pieces // chunk)
    pad = c * chunk + 1 - m
    if pad:
        track = np.concatenate([track, np.repeat(track[..., -1:], pad, axis=-1)], axis=-1)
    starts = track[..., :-1].reshape(3, r, c, chunk)
    ends = track[..., chunk::chunk]
    lo = np.minimum(starts.min(axis=-1), ends)
    hi = np.maximum(starts.max(axis=-1), ends)
    return lo, hi


def swept_pairs(cand_lo: np.ndarray, cand_hi: np.ndarray, cand_group: np.ndarray,
                ref_lo: np.ndarray, ref_hi: np.ndarray, ref_group: np.ndarray,
                groups: int, reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(candidate row, reference row, chunk) of every candidate box and reference box
    of the same group that are closer than `reach` on all three axes.

    cand_lo, cand_hi (3, R, C); ref_lo, ref_hi (3, Q, C); groups: which rows may meet
    (candidate group g against references of group g), ids 0..groups-1, references
    sorted by group. The sweep runs per (group, chunk) along the axis of x, y on
    which the reference boxes' centres spread most.
    """
    _, r, c = cand_lo.shape
    q = ref_lo.shape[1]
    centre = ref_lo[:2] + ref_hi[:2]
    spread = centre.max(axis=1) - centre.min(axis=1)  # (2, C)
    axis = (spread[1] > spread[0]).astype(np.intp)  # per chunk: 0 x, 1 y
    chunks = np.arange(c)
    key_lo = ref_lo[axis, :, chunks]  # (C, Q)
    key_hi = ref_hi[axis, :, chunks]
    width = (key_hi - key_lo).max(axis=1)  # (C,)
    # One sorted array of all (group, chunk) blocks: a block's keys are offset by
    # block * stride, larger than any span of coordinates and reach.
    lo_all = min(float(cand_lo.min()), float(ref_lo.min()))
    hi_all = max(float(cand_hi.max()), float(ref_hi.max()))
    stride = (hi_all - lo_all) + 4.0 * reach + float(width.max()) + 1.0
    block_ref = ref_group[None, :] * c + chunks[:, None]  # (C, Q)
    keys = (key_lo - lo_all) + block_ref * stride
    order = np.argsort(keys.reshape(-1), kind="stable")
    sorted_keys = keys.reshape(-1)[order]
    cq_lo = cand_lo[axis, :, chunks]  # (C, R)
    cq_hi = cand_hi[axis, :, chunks]
    block_cand = cand_group[None, :] * c + chunks[:, None]  # (C, R)
    offset = block_cand * stride - lo_all
    first = np.searchsorted(sorted_keys, cq_lo - reach - width[:, None] + offset, "left")
    last = np.searchsorted(sorted_keys, cq_hi + reach + offset, "left")
    # The keys of another block are at least `stride` away: the ranges stay inside
    # the query's own block.
    counts = (last - first).reshape(-1)
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, empty
    query = np.repeat(np.arange(c * r), counts)  # flat (C, R) index of the candidate box
    starts = np.repeat(first.reshape(-1) - np.cumsum(counts) + counts, counts)
    pos = np.arange(total)
    pos += starts
    ref_box = order.take(pos)  # flat (C, Q) index of the reference box
    # The other axes (and the sweep axis' upper side), on flat (axis, box) arrays.
    c_lo = cand_lo.transpose(0, 2, 1).reshape(3, c * r)
    c_hi = cand_hi.transpose(0, 2, 1).reshape(3, c * r)
    r_lo = ref_lo.transpose(0, 2, 1).reshape(3, c * q)
    r_hi = ref_hi.transpose(0, 2, 1).reshape(3, c * q)
    near = c_lo.take(query, axis=1)
    near -= r_hi.take(ref_box, axis=1)
    ok = (near < reach).all(axis=0)
    far = r_lo.take(ref_box, axis=1)
    far -= c_hi.take(query, axis=1)
    ok &= (far < reach).all(axis=0)
    query, ref_box = query[ok], ref_box[ok]
    return query % r, ref_box % q, query // r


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
    c_lo, c_hi = _chunk_boxes(cand, chunk)
    r_lo, r_hi = _chunk_boxes(ref, chunk)
    i, j, k = swept_pairs(c_lo, c_hi, cand_group, r_lo, r_hi, ref_group, groups, reach)
    keep = cand_uav[i] != ref_uav[j]
    i, j, k = i[keep], j[keep], k[keep]
    if i.size == 0:
        return out
    # The pieces of each pair's chunk (the last chunk may have fewer), as flat
    # indices into the (rows * (P+1)) points and (rows * P) pieces (np.take gathers).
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
