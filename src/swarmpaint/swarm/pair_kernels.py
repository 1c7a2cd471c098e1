"""Compiled loops over close pairs: the controller's per-tick work at show scale (issue 12).

At 16 000 drones the controller handles about 60 000 close pairs a tick. Written as whole-array
numpy, each step over them (gather both ends, subtract, dot, compare, take the kept rows) is a
pass over memory with its own temporary arrays; these loops do the same arithmetic in one pass
each, compiled by numba. They compute exactly what their numpy forms did (same formulas; sums
over pairs in pair order), so the controller's guarantees are unchanged:

- :func:`measure_pairs`: the candidate pairs closer than a radius, with distances and unit vectors;
- :func:`closing_speeds`: how fast each pair closes, ``(v_i - v_j) . u``;
- :func:`scatter_pairs`: each pair's vector added to its point i and subtracted from its point j;
- :func:`limit_norms`: rows scaled down to a largest length.

A light show's planner has one more (:func:`swap_crossing_pairs`): in a swarm of 20 000 drones
the first round of untangling swaps goals in hundreds of thousands of pairs, one after another.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

COINCIDENT_M = 1e-12
"""Points closer than this get the unit vector +x (any direction is as good)."""


@numba.njit(cache=True)
def measure_pairs(
    points_m: FloatArray, i: IntArray, j: IntArray, radius_m: float
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """The pairs ``(i, j)`` whose points are at most ``radius_m`` apart: their indices,
    distances ``(k,)`` and unit vectors from i to j ``(k, 3)`` (+x for coincident points)."""
    count = i.shape[0]
    keep_i = np.empty(count, np.intp)
    keep_j = np.empty(count, np.intp)
    d = np.empty(count)
    u = np.empty((count, 3))
    limit = radius_m * radius_m
    k = 0
    for q in range(count):
        a, b = i[q], j[q]
        dx = points_m[b, 0] - points_m[a, 0]
        dy = points_m[b, 1] - points_m[a, 1]
        dz = points_m[b, 2] - points_m[a, 2]
        squared = dx * dx + dy * dy + dz * dz
        if squared > limit:
            continue
        dist = np.sqrt(squared)
        keep_i[k], keep_j[k], d[k] = a, b, dist
        if dist > COINCIDENT_M:
            u[k, 0], u[k, 1], u[k, 2] = dx / dist, dy / dist, dz / dist
        else:
            u[k, 0], u[k, 1], u[k, 2] = 1.0, 0.0, 0.0
        k += 1
    return keep_i[:k], keep_j[:k], d[:k], u[:k]


@numba.njit(cache=True)
def closing_speeds(velocities: FloatArray, i: IntArray, j: IntArray, u: FloatArray) -> FloatArray:
    """``(v_i - v_j) . u`` per pair ``(p,)``: how fast each pair closes [m/s]."""
    out = np.empty(i.shape[0])
    for q in range(i.shape[0]):
        a, b = i[q], j[q]
        out[q] = (
            (velocities[a, 0] - velocities[b, 0]) * u[q, 0]
            + (velocities[a, 1] - velocities[b, 1]) * u[q, 1]
            + (velocities[a, 2] - velocities[b, 2]) * u[q, 2]
        )
    return out


@numba.njit(cache=True)
def scatter_pairs(n: int, i: IntArray, j: IntArray, values: FloatArray) -> FloatArray:
    """``(n, 3)``: each pair's ``values`` row added to point i and subtracted from point j;
    indices ``>= n`` (obstacle points) take nothing."""
    plus = np.zeros((n, 3))
    minus = np.zeros((n, 3))
    for q in range(i.shape[0]):
        a, b = i[q], j[q]
        for c in range(3):
            if a < n:
                plus[a, c] += values[q, c]
            if b < n:
                minus[b, c] += values[q, c]
    return plus - minus


@numba.njit(cache=True)
def limit_norms(vectors: FloatArray, limit: float) -> FloatArray:
    """``vectors`` ``(k, 3)`` with every row longer than ``limit`` scaled to that length."""
    out = np.empty_like(vectors)
    for q in range(vectors.shape[0]):
        x, y, z = vectors[q, 0], vectors[q, 1], vectors[q, 2]
        scale = min(1.0, limit / max(np.sqrt(x * x + y * y + z * z), 1e-12))
        out[q, 0], out[q, 1], out[q, 2] = x * scale, y * scale, z * scale
    return out


@numba.njit(cache=True)
def swap_crossing_pairs(
    starts_m: FloatArray,
    goals_m: FloatArray,
    perm: IntArray,
    pairs: IntArray,
    swapped: npt.NDArray[np.bool_],
) -> None:
    """Swap, in place and pair after pair, the goals (and ``perm`` entries) of each pair ``(a, b)``
    of ``pairs`` ``(k, 2)`` whose start and goal offsets point apart, ``(x_a - x_b) . (g_a -
    g_b) < 0``, with the goals as the pairs before it left them; mark both in ``swapped``."""
    for q in range(pairs.shape[0]):
        a, b = pairs[q, 0], pairs[q, 1]
        dot = 0.0
        for d in range(3):
            dot += (starts_m[a, d] - starts_m[b, d]) * (goals_m[a, d] - goals_m[b, d])
        if dot < -1e-12:
            for d in range(3):
                goals_m[a, d], goals_m[b, d] = goals_m[b, d], goals_m[a, d]
            perm[a], perm[b] = perm[b], perm[a]
            swapped[a] = swapped[b] = True
