"""Logistic-map chaos, eq. (20): x_{n+1} = mu x_n (1 - x_n), mu = 4 (fully chaotic)."""

from __future__ import annotations

import numpy as np

MU = 4.0  # eq. (20): "When mu is 4, the chaotic motion is in a completely chaotic state"
# Keeps a sequence off the map's absorbing point 0 (rounding can land on it).
EDGE = 1e-12


def logistic_map(z: np.ndarray) -> np.ndarray:
    """One step of eq. (20) on z in (0, 1), any shape; a new array."""
    out = MU * z
    out *= 1.0 - z
    np.minimum(out, 1.0 - EDGE, out=out)
    return np.maximum(out, EDGE, out=out)


def chaotic_sequence(z0: np.ndarray, length: int) -> np.ndarray:
    """length successive logistic iterates from z0 (...): (length, ...)."""
    out = np.empty((length,) + z0.shape)
    z = z0
    for i in range(length):
        z = logistic_map(z)
        out[i] = z
    return out


def uniform_from_chaos(z: np.ndarray) -> np.ndarray:
    """(2 / pi) asin(sqrt(z)): the logistic map at mu = 4 is conjugate to the tent map
    through z = sin^2(pi u / 2), so this turns a logistic sequence (invariant density
    1 / (pi sqrt(z (1 - z))), piled up at 0 and 1) into a uniformly spread one with
    the same chaotic order. Used when mapping chaos onto the bounds (docs/model.md)."""
    out = np.sqrt(z)
    np.arcsin(out, out=out)
    out *= 2.0 / np.pi
    return out


def seed_state(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Initial values x0 in (0, 1) for chaotic sequences, away from the map's fixed points."""
    return rng.uniform(0.05, 0.95, size=shape)


def chaotic_population(rng: np.random.Generator, lower: np.ndarray, span: np.ndarray,
                       count: int) -> np.ndarray:
    """Chaotic initialisation (sec. 3.2.2): `count` logistic iterates per pack, mapped
    uniformly (uniform_from_chaos) onto the bounds lower (U, 1, D) + span (U, 1, D):
    (U, count, D)."""
    u, _, d = lower.shape
    seq = uniform_from_chaos(chaotic_sequence(seed_state(rng, (u, d)), count))
    return lower + span * seq.transpose(1, 0, 2)


# Chaotic local search: candidates per pack per iteration (successive logistic
# iterates). The search radius, a fraction of each variable's local scale
# (FleetOptimizer.local_scale: an offset's range, a height's safe height), starts at
# CLS_RADIUS_START and adapts per pack: x CLS_GROW after an iteration in which the
# pack's alpha improved, x CLS_SHRINK after one in which it stalled, within
# [CLS_RADIUS_MIN, CLS_RADIUS_MAX]; as the pack converges it shrinks over the
# iterations (docs/model.md).
CLS_POINTS = 2
CLS_RADIUS_START = 0.05
CLS_GROW = 1.2
CLS_SHRINK = 0.95
CLS_RADIUS_MIN = 1e-6
CLS_RADIUS_MAX = 0.2
# The fixed geometric schedule CGWO uses (from CLS_RADIUS_START to this).
CLS_RADIUS_END = 0.0001


def cls_radius(iteration: int, iterations: int) -> float:
    """A radius shrinking geometrically over the run, iteration 0..T-1 (CGWO)."""
    frac = iteration / max(iterations - 1, 1)
    return CLS_RADIUS_START * (CLS_RADIUS_END / CLS_RADIUS_START) ** frac


def adapt_radius(radius: np.ndarray, improved: np.ndarray) -> np.ndarray:
    """Next radius fractions (U,) after an iteration; improved (U,): the alpha got better."""
    r = radius * np.where(improved, CLS_GROW, CLS_SHRINK)
    return np.minimum(np.maximum(r, CLS_RADIUS_MIN), CLS_RADIUS_MAX)


def chaotic_candidates(alpha_x: np.ndarray, z: np.ndarray, radius: np.ndarray
                       ) -> np.ndarray:
    """Eq. (21): alpha_x (U, 1, D), chaotic values z (U, C, D), radius (U, 1, D) -> (U, C, D)."""
    return alpha_x + radius * (z - 0.5)
