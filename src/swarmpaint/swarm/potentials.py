"""The paper's attractive and repulsive potentials and their gradients (paper III.D, Eqs. 2-4).

Attraction to the goal ``q_g``:  ``U_a(q) = 1/2 k_a |q - q_g|^2``, so ``-grad U_a = -k_a (q - q_g)``.

Repulsion from another drone or an obstacle point at distance ``d`` (the paper writes ``q`` for the
distance):  ``U_r(d) = 1/2 k_r (1/d - 1/r0)^2 d^2`` for ``d <= r0``, else 0. The ``d^2`` factor
cancels the pole of Khatib's classic potential: ``(1/d - 1/r0) d = 1 - d/r0``, so
``U_r(d) = 1/2 k_r (1 - d/r0)^2``, and with ``u = (q - q_o) / d`` the unit vector away from the other,

    dU_r/dd = -(k_r / r0) (1 - d/r0),       -grad_q U_r = (k_r / r0) (1 - d/r0) u.

The push is continuous, zero at ``r0`` and *bounded* by ``k_r / r0`` (66.7 m/s with the paper's
k_r = 30, r0 = 0.45 m) at contact: this potential alone cannot guarantee a minimum separation,
which is why the paper's crossing test ends at 0.36 m and why :mod:`swarmpaint.swarm.controller`
adds a safety filter. The controller uses the negative gradient as a velocity command
(first-order gradient flow), so ``k_a`` is in 1/s and ``k_r`` in m^2/s.

Neighbours come from a k-d tree (pairs closer than ``r0``), O(n log n); :func:`dense_repulsion`
is the all-pairs O(n^2) evaluation kept as the paper-style baseline for the ``scale`` benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from swarmpaint.swarm import pair_kernels

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


@dataclass(frozen=True)
class Pairs:
    """Close pairs ``(i, j)`` of points: distance ``d_m`` ``(p,)``, unit vector ``u`` from i to j ``(p, 3)``."""

    i: IntArray
    j: IntArray
    d_m: FloatArray
    u: FloatArray

    def within(self, radius_m: float) -> Pairs:
        """The pairs closer than ``radius_m``."""
        if self.d_m.size == 0 or float(self.d_m.max()) < radius_m:
            return self
        return self.select(self.d_m < radius_m)

    def select(self, keep: npt.NDArray[np.bool_]) -> Pairs:
        """The pairs where ``keep`` ``(p,)`` is True.

        The kept indices are taken with ``np.take``, several times faster than boolean fancy
        indexing or ``np.compress`` on rows of ``u``.
        """
        return self.take(np.flatnonzero(keep))

    def take(self, index: IntArray) -> Pairs:
        """The pairs at positions ``index`` ``(k,)``."""
        return Pairs(
            np.take(self.i, index),
            np.take(self.j, index),
            np.take(self.d_m, index),
            np.take(self.u, index, axis=0),
        )


def norms(vectors: FloatArray) -> FloatArray:
    """Lengths ``(k,)`` of the rows of ``vectors`` ``(k, 3)`` (one ``einsum``, no temporaries)."""
    lengths: FloatArray = np.sqrt(np.einsum("ij,ij->i", vectors, vectors))
    return lengths


def gather(values: FloatArray, index: IntArray) -> FloatArray:
    """Rows ``values[index]``; ``np.take`` is several times faster than fancy indexing on rows."""
    rows: FloatArray = np.take(values, index, axis=0)
    return rows


def make_pairs(points_m: FloatArray, i: IntArray, j: IntArray) -> Pairs:
    """Distances and unit vectors for index pairs; coincident points get the direction +x."""
    offsets = gather(points_m, j)
    offsets -= gather(points_m, i)
    return pairs_from_offsets(i, j, offsets)


def pairs_from_offsets(
    i: IntArray, j: IntArray, offsets_m: FloatArray, squared_m2: FloatArray | None = None
) -> Pairs:
    """Pairs from their offsets ``points[j] - points[i]`` ``(p, 3)`` (overwritten by ``u``).

    ``squared_m2`` ``(p,)``: the offsets' squared lengths, when the caller has them already.
    """
    u = offsets_m
    d = np.sqrt(np.einsum("ij,ij->i", u, u) if squared_m2 is None else squared_m2)
    u /= np.maximum(d, 1e-12)[:, None]
    coincident = d <= 1e-12
    if np.any(coincident):
        u[coincident] = (1.0, 0.0, 0.0)
    return Pairs(i.astype(np.intp, copy=False), j.astype(np.intp, copy=False), d, u)


def tree_pairs(positions_m: FloatArray, radius_m: float) -> tuple[cKDTree, IntArray, IntArray]:
    """A k-d tree of ``positions_m`` and its index pairs ``i < j`` within ``radius_m``.

    The tree is built unbalanced and without node compaction: it is used for one query, and
    building it that way is about 3x faster at 10 000 drones for the same pairs.
    """
    tree = cKDTree(positions_m, balanced_tree=False, compact_nodes=False)
    ij = tree.query_pairs(radius_m, output_type="ndarray").reshape(-1, 2).astype(np.intp)
    return tree, np.ascontiguousarray(ij[:, 0]), np.ascontiguousarray(ij[:, 1])


def neighbour_pairs(
    positions_m: FloatArray, radius_m: float, obstacles_m: FloatArray | None = None
) -> Pairs:
    """Drone-drone pairs and drone-obstacle pairs closer than ``radius_m`` (:func:`tree_pairs`).

    Obstacle points are numbered after the drones: obstacle k has index ``n + k``.
    """
    n = positions_m.shape[0]
    tree, i, j = tree_pairs(positions_m, radius_m)
    if obstacles_m is not None and obstacles_m.shape[0] > 0:
        sparse = tree.sparse_distance_matrix(cKDTree(obstacles_m), radius_m, output_type="ndarray")
        i = np.concatenate([i, sparse["i"].astype(np.intp)])
        j = np.concatenate([j, sparse["j"].astype(np.intp) + n])
        positions_m = np.concatenate([positions_m, obstacles_m])
    return make_pairs(positions_m, i, j)


def attractive_potential(positions_m: FloatArray, goals_m: FloatArray, k_a: float) -> FloatArray:
    """``U_a`` per drone ``(n,)``."""
    diff = positions_m - goals_m
    potential: FloatArray = 0.5 * k_a * np.einsum("ij,ij->i", diff, diff)
    return potential


def attractive_gradient(positions_m: FloatArray, goals_m: FloatArray, k_a: float) -> FloatArray:
    """``grad U_a`` per drone ``(n, 3)``."""
    return k_a * (positions_m - goals_m)


def repulsive_potential(distance_m: npt.ArrayLike, k_r: float, r0_m: float) -> FloatArray:
    """``U_r(d)`` as printed in the paper, elementwise; 0 beyond ``r0_m``."""
    d = np.asarray(distance_m, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        printed = 0.5 * k_r * (1.0 / d - 1.0 / r0_m) ** 2 * d**2
    closed_form = 0.5 * k_r * (1.0 - d / r0_m) ** 2
    return np.where(d <= r0_m, np.where(d > 0, printed, closed_form), 0.0)


def repulsive_push(distance_m: npt.ArrayLike, k_r: float, r0_m: float) -> FloatArray:
    """``-dU_r/dd``: the size of the repulsive push, elementwise; 0 beyond ``r0_m``."""
    d = np.asarray(distance_m, dtype=np.float64)
    return np.where(d <= r0_m, (k_r / r0_m) * (1.0 - d / r0_m), 0.0)


def scatter_add(n: int, index: IntArray, values: FloatArray) -> FloatArray:
    """Sum rows of ``values`` ``(p, 3)`` into ``(n, 3)`` by ``index`` (vectorized, no Python loop).

    One ``np.bincount`` per coordinate on a contiguous column (``np.add.at`` is ~10x slower).
    """
    columns = np.ascontiguousarray(values.T)
    out = np.empty((n, 3))
    for k in range(3):
        out[:, k] = np.bincount(index, weights=columns[k], minlength=n)[:n]
    return out


def scatter_pairs(n: int, pairs: Pairs, values: FloatArray) -> FloatArray:
    """``(n, 3)``: each pair's ``values`` row added to its point i and subtracted from its point j."""
    return pair_kernels.scatter_pairs(n, pairs.i, pairs.j, values)


def repulsion(n: int, pairs: Pairs, k_r: float, r0_m: float) -> FloatArray:
    """``-sum grad U_r`` on each of the first ``n`` points from the given pairs ``(n, 3)``."""
    push = repulsive_push(pairs.d_m, k_r, r0_m)[:, None] * pairs.u
    return -scatter_pairs(n, pairs, push)


def total_potential(
    positions_m: FloatArray,
    goals_m: FloatArray,
    k_a: float,
    k_r: float,
    r0_m: float,
    obstacles_m: FloatArray | None = None,
) -> float:
    """Eq. 4: ``sum U_a + sum over close pairs of U_r`` (each pair once)."""
    pairs = neighbour_pairs(positions_m, r0_m, obstacles_m)
    attract = float(np.sum(attractive_potential(positions_m, goals_m, k_a)))
    return attract + float(np.sum(repulsive_potential(pairs.d_m, k_r, r0_m)))


def total_gradient(
    positions_m: FloatArray,
    goals_m: FloatArray,
    k_a: float,
    k_r: float,
    r0_m: float,
    obstacles_m: FloatArray | None = None,
) -> FloatArray:
    """Gradient of :func:`total_potential` with respect to every drone position ``(n, 3)``."""
    n = positions_m.shape[0]
    pairs = neighbour_pairs(positions_m, r0_m, obstacles_m)
    return attractive_gradient(positions_m, goals_m, k_a) - repulsion(n, pairs, k_r, r0_m)


def dense_repulsion(
    positions_m: FloatArray, k_r: float, r0_m: float, obstacles_m: FloatArray | None = None
) -> FloatArray:
    """Same as :func:`repulsion` over neighbour pairs, but from all ``n^2`` pairs (paper baseline)."""
    n = positions_m.shape[0]
    others = positions_m if obstacles_m is None else np.concatenate([positions_m, obstacles_m])
    diff = positions_m[:, None, :] - others[None, :, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    np.fill_diagonal(d[:, :n], np.inf)
    push = np.where(d <= r0_m, (k_r / r0_m) * (1.0 - d / r0_m), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(d > 0, push / d, 0.0)
    force: FloatArray = np.einsum("ij,ijk->ik", scale, diff)
    return force
