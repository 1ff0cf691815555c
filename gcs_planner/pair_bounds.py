"""Lower bounds of the separation of every two timed tracks, from space-time boxes.

A track flies linearly between its vertices, so within a time window it stays inside
the box of its positions at the window's ends and of the vertices inside it. Two
tracks are at least as far apart, during a window both fly in, as their boxes are on
the axis where the boxes are farthest apart. The boxes are taken in a frame moving
at the fleet's mean velocity over the window (the distance of two UAVs at one moment
is the same in any frame; a fleet flying one way sweeps boxes of its deviations from
the common motion instead of a window's whole flight); the smallest of these over the
windows bounds their separation from below. `verify_tracks` computes the exact separation
only of the pairs whose bound could matter (below the limit, or below the closest pair
found so far): for a large fleet most pairs never come near each other.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# Window length (s): ~1 km of flight at 50 m/s.
WINDOW_S = 20.0


def _positions(points_m: np.ndarray, times_s: np.ndarray, edges: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Times (W+1,) and positions (W+1, 3) of one track at the window edges, each
    clipped into the track's own times."""
    at = np.clip(edges, times_s[0], times_s[-1])
    return at, np.stack([np.interp(at, times_s, points_m[:, i]) for i in range(3)], axis=1)


def _boxes(points_m: np.ndarray, times_s: np.ndarray, edges: np.ndarray, at: np.ndarray,
           pos: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """lo, hi (W, 3) of one track per window [edges[w], edges[w+1]] in the frame that
    moves at velocity[w] (W, 3) through the window's middle; NaN where the track does
    not fly in the window. at, pos: `_positions` of the track."""
    w = len(edges) - 1
    t0, t1 = times_s[0], times_s[-1]
    middle = 0.5 * (edges[:-1] + edges[1:])
    start = pos[:-1] - velocity * (at[:-1] - middle)[:, None]
    end = pos[1:] - velocity * (at[1:] - middle)[:, None]
    lo = np.minimum(start, end)
    hi = np.maximum(start, end)
    inner = (times_s > edges[0]) & (times_s < edges[-1])
    which = np.searchsorted(edges, times_s[inner], side="right") - 1
    moved = points_m[inner] - velocity[which] * (times_s[inner] - middle[which])[:, None]
    np.minimum.at(lo, which, moved)
    np.maximum.at(hi, which, moved)
    absent = (edges[1:] < t0) | (edges[:-1] > t1)
    lo[absent] = np.nan
    hi[absent] = np.nan
    assert lo.shape == (w, 3)
    return lo, hi


def separation_lower_bounds(points_m: Sequence[np.ndarray], times_s: Sequence[np.ndarray],
                            window_s: float = WINDOW_S) -> np.ndarray:
    """(U, U) lower bounds (m) of the distance of tracks i and j at equal times, over
    the times both fly; inf for pairs that never fly at the same time (and on the
    diagonal). points_m[i] (M_i, 3) in m, times_s[i] (M_i,) non-decreasing."""
    u = len(points_m)
    start = min(float(t[0]) for t in times_s)
    end = max(float(t[-1]) for t in times_s)
    count = max(1, int(np.ceil((end - start) / window_s)))
    edges = start + (end - start) * np.arange(count + 1) / count
    points = [np.asarray(p, dtype=np.float64) for p in points_m]
    times = [np.asarray(t, dtype=np.float64) for t in times_s]
    at, pos = zip(*(_positions(p, t, edges) for p, t in zip(points, times, strict=True)),
                  strict=True)
    # The frame of each window moves at the fleet's mean velocity over it (any common
    # motion keeps the bound; this one shrinks the boxes of a fleet flying one way).
    span = np.maximum(np.diff(edges), 1e-9)[:, None]
    velocity = np.mean([np.diff(p, axis=0) / span for p in pos], axis=0)  # (W, 3)
    lo = np.empty((u, count, 3))
    hi = np.empty((u, count, 3))
    for k in range(u):
        lo[k], hi[k] = _boxes(points[k], times[k], edges, at[k], pos[k], velocity)
    out = np.full((u, u), np.inf)
    for k in range(u - 1):  # one row of pairs at a time: memory (U, W, 3)
        gap = np.maximum(lo[k + 1:] - hi[k], lo[k] - hi[k + 1:])  # (U-k-1, W, 3)
        gap = np.maximum(gap.max(axis=2), 0.0)  # NaN (absent) stays NaN
        gap = np.where(np.isnan(gap), np.inf, gap)
        out[k, k + 1:] = gap.min(axis=1)
    out = np.minimum(out, out.T)
    return out
