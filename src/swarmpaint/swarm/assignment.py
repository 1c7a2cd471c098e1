"""Drone-to-slot assignment that minimises total squared travel, and what it guarantees in flight.

Minimising the sum of *squared* distances (not distances) is the choice of CAPT (Turpin, Michael,
Kumar, "Concurrent assignment and planning of trajectories for multiple robots", IJRR 2014). With
that assignment no swap of two drones' goals shortens the total, which for every pair ``i, j``
means ``(x_i - x_j) . (g_i - g_j) >= 0`` (start offset and goal offset never point apart). Flown
as *synchronized straight lines* -- every drone at ``x + s (g - x)`` with one shared ``s`` going
from 0 to 1 -- a pair's offset is then ``(1 - s) dx + s dg`` with ``dx . dg >= 0``, whose length is
at least ``|dx| |dg| / sqrt(|dx|^2 + |dg|^2)``: when all starts and all goals are at least
``sqrt(2) d`` apart, the drones stay at least ``d`` apart all the way (:func:`capt_separation_m`;
CAPT states it for discs of radius R as separations above ``2 sqrt(2) R``).
:func:`synchronized_clearance_m` computes the smallest distance along such paths exactly, for any
assignment.

How the assignment is computed:

* up to ``exact_limit`` drones (EXACT_LIMIT), exactly: :func:`scipy.optimize.linear_sum_assignment`
  on the ``(n, n)`` cost matrix (cost grows as n^3, and the matrix as n^2);
* above it, without the dense matrix: both sets are split into the same number of spatial blocks
  of at most ``block_size`` drones by recursive cuts at the same rank along the widest axis (the
  one-dimensional optimum at every level), each block is solved exactly; up to
  ``GROUPS * GROUP_MAX`` drones a coarse candidate is tried too (:func:`_assign_by_groups`: small
  groups of each set matched by their centres, which follows a turn between two similar
  formations) and the lower total kept; then ``refine_passes`` passes regroup the drones with their current slots into new blocks (cut in
  a turned frame on drone and slot position together, both scaled to unit spread) and solve
  each of those exactly, which can only lower the total. A sparse nearest-neighbour matching
  (``scipy.sparse.csgraph.min_weight_full_bipartite_matching``) was slower by orders of
  magnitude on regular grids (their many equal costs) and an auction on the nearest-neighbour
  graph needed tens of thousands of rounds; ``docs/light-shows.md`` gives the measurements.

The blocks leave a few pairs whose offsets point apart at their borders, and such a pair can
meet on the way. :func:`untangle` swaps the goals of every such pair that comes near, which
restores CAPT's condition for exactly the pairs where it matters; light shows and the fleet's
formation changes above EXACT_LIMIT drones untangle their assignment.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from swarmpaint.errors import InputDataError
from swarmpaint.swarm.pair_kernels import swap_crossing_pairs

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

EXACT_LIMIT = 1000
"""Largest swarm assigned exactly (its cost matrix: 8 MB; above it the blocks)."""
BLOCK_SIZE = 64
"""Drones per block above EXACT_LIMIT: small blocks are fast and lose little (docs/light-shows.md)."""
REFINE_PASSES = 3
"""Regrouping passes after the blocks."""
GROUPS = 512
"""Groups per set of the coarse candidate (:func:`_assign_by_groups`) ..."""
GROUP_MAX = 8
"""... tried up to GROUPS * GROUP_MAX drones: larger groups follow a turn less well (measured on a
grid to a turned grid: 0.4 % above the optimum with groups of 4 drones, 6.7 % with 16, worse than
the blocks with 62), and more groups make their matching slow."""
DENSE_PAIRS_LIMIT = 512
"""Up to this many drones :func:`synchronized_clearance_m` checks every pair."""
UNTANGLE_WITHIN_M = 1.0
"""Pairs that come this close [m] on their way are untangled (:func:`untangle`): more than any
safety distance plus margin the configuration allows by default."""
UNTANGLE_ROUNDS = 50
"""Most rounds :func:`untangle` makes; each lowers the total squared travel, and 14 sufficed
for 20 000 drones between two keyframes of the bundled show."""


def assign_slots(
    positions_m: npt.ArrayLike,
    slots_m: npt.ArrayLike,
    exact_limit: int = EXACT_LIMIT,
    block_size: int = BLOCK_SIZE,
    refine_passes: int = REFINE_PASSES,
) -> IntArray:
    """Permutation ``perm`` ``(n,)`` so that ``slots_m[perm]`` are the goals of drones 0..n-1.

    Minimises ``sum |positions_m[i] - slots_m[perm[i]]|^2`` exactly for ``n <= exact_limit``;
    above it by blocks of at most ``min(block_size, exact_limit)`` drones and ``refine_passes``
    regrouping passes (module docstring).
    """
    positions, slots = _checked_sets(positions_m, slots_m, "positions", "slots")
    if exact_limit < 1 or block_size < 1 or refine_passes < 0:
        raise InputDataError(
            f"assignment needs exact_limit >= 1, block_size >= 1 and refine_passes >= 0, got "
            f"{exact_limit}, {block_size} and {refine_passes}"
        )
    n = positions.shape[0]
    everyone = np.arange(n)
    perm = np.empty(n, dtype=np.intp)
    if n <= exact_limit:
        _solve_exactly(positions, slots, everyone, everyone, perm)
        return perm
    size = min(block_size, exact_limit)
    scaled_positions, scaled_slots = _unit_spread(positions), _unit_spread(slots)
    _assign_blocks(positions, slots, everyone, everyone, perm, size)
    if n <= GROUPS * GROUP_MAX:
        coarse = _assign_by_groups(positions, slots, scaled_positions, scaled_slots)
        if total_squared_travel_m2(positions, slots, coarse) < total_squared_travel_m2(
            positions, slots, perm
        ):
            perm = coarse
    for k in range(refine_passes):
        turn = _turn_about_z(0.4 + 0.7 * k)
        key = np.hstack([scaled_positions @ turn, scaled_slots[perm] @ turn])
        for group in _leaves(key, everyone, size):
            _solve_exactly(positions, slots, group, perm[group].copy(), perm)
    return perm


def is_exact(n_drones: int, exact_limit: int = EXACT_LIMIT) -> bool:
    """True when :func:`assign_slots` finds the exact optimum for ``n_drones`` drones."""
    return n_drones <= exact_limit


def total_squared_travel_m2(
    positions_m: npt.ArrayLike, slots_m: npt.ArrayLike, perm: npt.ArrayLike
) -> float:
    """Sum of squared distances [m^2] from each drone to its assigned slot."""
    diff = np.asarray(positions_m) - np.asarray(slots_m)[np.asarray(perm)]
    return float(np.einsum("ij,ij->", diff, diff))


def capt_separation_m(distance_m: float) -> float:
    """Start and goal separation [m] above which optimal synchronized straight lines keep
    ``distance_m`` between every two drones: ``sqrt(2) distance_m`` (module docstring)."""
    return math.sqrt(2.0) * distance_m


def synchronized_clearance_m(
    starts_m: npt.ArrayLike, goals_m: npt.ArrayLike, within_m: float
) -> float:
    """Smallest distance [m] between two drones flying synchronized straight lines, if below
    ``within_m``; ``within_m`` when no pair comes that close (``inf`` for fewer than two drones).

    Drone ``i`` flies ``starts_m[i] + s (goals_m[i] - starts_m[i])``, one ``s`` in [0, 1] for all.
    Each pair's offset moves linearly in ``s``, so its closest approach is exact: the offset at
    ``s* = clip(-r . w / |w|^2, 0, 1)`` for start offset ``r`` and change ``w``. Up to
    DENSE_PAIRS_LIMIT drones every pair is checked; above, only the pairs closer than
    ``within_m + L / K`` at one of ``K + 1`` evenly spaced ``s`` (``L`` the longest path,
    ``K = ceil(L / within_m)``): a pair closer than ``within_m`` at some ``s`` is closer than that
    at the nearest of them, because two drones' offset changes by at most ``2 L`` over all of ``s``.
    """
    starts, goals = _checked_sets(starts_m, goals_m, "starts", "goals")
    if not (math.isfinite(within_m) and within_m > 0):
        raise InputDataError(f"within_m must be a positive number of metres, got {within_m}")
    n = starts.shape[0]
    if n < 2:
        return math.inf
    candidates: Iterable[tuple[IntArray, IntArray]]
    if n <= DENSE_PAIRS_LIMIT:
        candidates = [np.triu_indices(n, k=1)]
    else:
        candidates = _pairs_that_may_meet(starts, goals, within_m)
    closest_m = [np.min(_closest_approach_m(starts, goals, i, j)) for i, j in candidates if i.size]
    return min(within_m, float(min(closest_m, default=within_m)))


def _pairs_that_may_meet(
    starts: FloatArray, goals: FloatArray, within_m: float
) -> Iterator[tuple[IntArray, IntArray]]:
    """Candidate pairs of :func:`synchronized_clearance_m`, those of each of ``K + 1`` snapshots
    along the paths in turn (a pair near in several comes several times: cheaper than sorting
    millions of pairs to drop the repeats)."""
    moves = goals - starts
    longest_m = float(np.max(np.sqrt(np.einsum("ij,ij->i", moves, moves))))
    slices = max(1, math.ceil(longest_m / within_m))
    radius_m = within_m + longest_m / slices
    for s in np.linspace(0.0, 1.0, slices + 1):
        pairs = cKDTree(starts + s * moves).query_pairs(radius_m, output_type="ndarray")
        yield pairs[:, 0], pairs[:, 1]


def _closest_approach_m(
    starts: FloatArray, goals: FloatArray, i: IntArray, j: IntArray
) -> FloatArray:
    """Closest distance ``(p,)`` [m] of each pair ``i, j`` over the synchronized straight lines."""
    offset = starts[i] - starts[j]
    change = (goals[i] - goals[j]) - offset
    change_sq = np.einsum("ij,ij->i", change, change)
    along = -np.einsum("ij,ij->i", offset, change) / np.maximum(change_sq, 1e-300)
    s = np.where(change_sq > 0.0, np.clip(along, 0.0, 1.0), 0.0)
    nearest = offset + s[:, None] * change
    closest: FloatArray = np.sqrt(np.einsum("ij,ij->i", nearest, nearest))
    return closest


def _checked_sets(
    first_m: npt.ArrayLike, second_m: npt.ArrayLike, first: str, second: str
) -> tuple[FloatArray, FloatArray]:
    a = np.asarray(first_m, dtype=np.float64)
    b = np.asarray(second_m, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape:
        raise InputDataError(
            f"assignment needs {first} and {second} of the same shape (n, 3), "
            f"got {a.shape} and {b.shape}"
        )
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise InputDataError(f"assignment got non-finite {first} or {second}; check the inputs")
    return a, b


def _solve_exactly(
    positions: FloatArray, slots: FloatArray, drones: IntArray, targets: IntArray, perm: IntArray
) -> None:
    """``perm[drones]`` = the optimal assignment of ``drones`` to ``targets``."""
    rows, cols = linear_sum_assignment(cdist(positions[drones], slots[targets], "sqeuclidean"))
    perm[drones[rows]] = targets[cols]


def _assign_blocks(
    positions: FloatArray,
    slots: FloatArray,
    drones: IntArray,
    targets: IntArray,
    perm: IntArray,
    size: int,
) -> None:
    """Split drones and targets at the same rank along their widest axis until blocks fit."""
    if drones.size <= size:
        _solve_exactly(positions, slots, drones, targets, perm)
        return
    both = np.concatenate([positions[drones], slots[targets]])
    axis = int(np.argmax(np.ptp(both, axis=0)))
    half = drones.size // 2
    drone_order = drones[np.argsort(positions[drones, axis], kind="stable")]
    target_order = targets[np.argsort(slots[targets, axis], kind="stable")]
    _assign_blocks(positions, slots, drone_order[:half], target_order[:half], perm, size)
    _assign_blocks(positions, slots, drone_order[half:], target_order[half:], perm, size)


def _assign_by_groups(
    positions: FloatArray, slots: FloatArray, scaled_positions: FloatArray, scaled_slots: FloatArray
) -> IntArray:
    """The coarse candidate: drones and slots each cut into GROUPS groups of equal size (their own
    median cuts, at unit spread), the groups matched by their centres' least total squared
    distance, and each matched pair of groups solved exactly. It follows a turn between two
    similar formations, which cuts of both sets at the same rank do not."""
    n = positions.shape[0]
    depth = min(int(math.log2(GROUPS)), int(math.log2(n)))
    everyone = np.arange(n)
    drone_groups = _halves(scaled_positions, everyone, depth)
    slot_groups = _halves(scaled_slots, everyone, depth)
    drone_sizes = np.array([g.size for g in drone_groups])
    slot_sizes = np.array([g.size for g in slot_groups])
    drone_centres = np.array([scaled_positions[g].mean(axis=0) for g in drone_groups])
    slot_centres = np.array([scaled_slots[g].mean(axis=0) for g in slot_groups])
    cost = cdist(drone_centres, slot_centres, "sqeuclidean") * drone_sizes[:, None]
    cost[drone_sizes[:, None] != slot_sizes[None, :]] = np.inf
    perm = np.empty(n, dtype=np.intp)
    for row, col in zip(*linear_sum_assignment(cost), strict=True):
        _solve_exactly(positions, slots, drone_groups[row], slot_groups[col], perm)
    return perm


def _halves(keys: FloatArray, members: IntArray, depth: int) -> list[IntArray]:
    """``members`` halved ``depth`` times by median cuts of ``keys`` rows along the widest axis
    (``2^depth`` groups whose sizes differ by at most one, the same sizes for any keys)."""
    if depth == 0:
        return [members]
    axis = int(np.argmax(np.ptp(keys[members], axis=0)))
    order = members[np.argsort(keys[members, axis], kind="stable")]
    half = members.size // 2
    return _halves(keys, order[:half], depth - 1) + _halves(keys, order[half:], depth - 1)


def _leaves(keys: FloatArray, members: IntArray, size: int) -> list[IntArray]:
    """``members`` in groups of at most ``size``, by recursive median cuts of ``keys`` rows."""
    if members.size <= size:
        return [members]
    axis = int(np.argmax(np.ptp(keys[members], axis=0)))
    order = members[np.argsort(keys[members, axis], kind="stable")]
    half = members.size // 2
    return _leaves(keys, order[:half], size) + _leaves(keys, order[half:], size)


def _unit_spread(points: FloatArray) -> FloatArray:
    """``points`` about their mean, scaled to unit root-mean-square distance from it."""
    centred = points - points.mean(axis=0)
    spread = math.sqrt(float(np.mean(np.einsum("ij,ij->i", centred, centred))))
    scaled: FloatArray = centred / spread if spread > 0 else centred
    return scaled


def _turn_about_z(angle_rad: float) -> FloatArray:
    cos, sin = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[cos, sin, 0.0], [-sin, cos, 0.0], [0.0, 0.0, 1.0]])


def untangle(starts_m: FloatArray, goals_m: FloatArray, within_m: float) -> npt.NDArray[np.intp]:
    """Permutation ``perm`` ``(n,)``: ``goals_m[perm]`` are the goals with those of drones that
    come within ``within_m`` on their synchronized straight lines swapped while the swap lowers
    their squared travel.

    Two drones ``i, j`` with ``(x_i - x_j) . (g_i - g_j) < 0`` save ``2 |(x_i - x_j) . (g_i -
    g_j)|`` of squared travel by swapping goals, so the rounds end; afterwards no pair that comes
    near has start and goal offsets pointing apart, which is CAPT's condition (module docstring of
    :mod:`swarmpaint.swarm.assignment`) for exactly those pairs. The block assignment above
    EXACT_LIMIT drones leaves a few such pairs at block borders; this finds them like
    :func:`~swarmpaint.swarm.assignment.synchronized_clearance_m` does, from k-d trees at
    ``K + 1`` evenly spaced ``s``. A round after the first tests only the pairs of drones whose
    goals the round before swapped: the other pairs passed, and their paths have not changed.
    """
    goals = goals_m.copy()
    perm = np.arange(len(goals))
    moved = np.ones(len(goals), dtype=bool)  # drones whose goal changed since their pairs' test
    for _ in range(UNTANGLE_ROUNDS):
        longest_m = float(np.max(np.linalg.norm(goals - starts_m, axis=1), initial=0.0))
        steps = max(1, math.ceil(longest_m / within_m))
        radius_m = within_m + longest_m / steps
        swapped = np.zeros(len(goals), dtype=bool)
        for s in np.linspace(0.0, 1.0, steps + 1):
            # A pair of drones neither of which got a new goal passed this test last round.
            pairs = _pairs_of(starts_m + s * (goals - starts_m), moved | swapped, radius_m)
            swap_crossing_pairs(starts_m, goals, perm, pairs, swapped)
        if not swapped.any():
            break
        moved = swapped
    return perm


def _pairs_of(points_m: FloatArray, which: npt.NDArray[np.bool_], radius_m: float) -> IntArray:
    """Pairs ``(k, 2)`` of indices of ``points_m`` closer than ``radius_m``, one of them in ``which``.

    Once a quarter or fewer of the drones are in ``which``, a tree of those alone is searched
    against all (quicker from there on): the last rounds of :func:`untangle` look at thousands of
    pairs, not the millions of a whole swarm.
    """
    if np.count_nonzero(which) > len(points_m) // 4:
        every: IntArray = cKDTree(points_m).query_pairs(radius_m, output_type="ndarray")
        return every[which[every[:, 0]] | which[every[:, 1]]]
    chosen = np.flatnonzero(which)
    near = cKDTree(points_m[chosen]).sparse_distance_matrix(
        cKDTree(points_m), radius_m, output_type="ndarray"
    )
    pairs = np.stack([chosen[near["i"]], near["j"]], axis=1)
    distinct: IntArray = pairs[pairs[:, 0] != pairs[:, 1]]
    return distinct
