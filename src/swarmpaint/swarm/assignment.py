"""Drone-to-slot assignment that minimises total squared travel (paper III.A formation changes).

Minimising the sum of *squared* distances (not distances) is the choice of CAPT (Turpin et al.,
"Concurrent assignment and planning of trajectories", 2014): with it, straight-line moves of drones
that start and end far enough apart never cross, so a formation change does not send drones through
each other needlessly. The exact problem is solved by :func:`scipy.optimize.linear_sum_assignment`
on the ``(n, n)`` cost matrix. Above ``exact_limit`` drones that matrix no longer fits comfortably
in memory (10 000 drones: 800 MB), so both sets are split into the same number of spatial blocks by
recursive median cuts along their widest axis and each block is solved exactly; the result is a
permutation that is optimal within blocks.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from swarmpaint.errors import InputDataError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

EXACT_LIMIT = 1500


def assign_slots(
    positions_m: npt.ArrayLike, slots_m: npt.ArrayLike, exact_limit: int = EXACT_LIMIT
) -> IntArray:
    """Permutation ``perm`` ``(n,)`` so that ``slots_m[perm]`` are the goals of drones 0..n-1.

    Minimises ``sum |positions_m[i] - slots_m[perm[i]]|^2`` exactly for ``n <= exact_limit``, and
    within spatial blocks of at most ``exact_limit`` drones above it.
    """
    positions = np.asarray(positions_m, dtype=np.float64)
    slots = np.asarray(slots_m, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3 or slots.shape != positions.shape:
        raise InputDataError(
            f"assignment needs positions and slots of the same shape (n, 3), "
            f"got {positions.shape} and {slots.shape}"
        )
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(slots))):
        raise InputDataError("assignment got non-finite positions or slots; check the inputs")
    if exact_limit < 1:
        raise InputDataError(f"exact_limit must be at least 1, got {exact_limit}")
    perm = np.empty(positions.shape[0], dtype=np.intp)
    _assign_block(positions, slots, np.arange(len(perm)), np.arange(len(perm)), perm, exact_limit)
    return perm


def total_squared_travel_m2(
    positions_m: npt.ArrayLike, slots_m: npt.ArrayLike, perm: npt.ArrayLike
) -> float:
    """Sum of squared distances [m^2] from each drone to its assigned slot."""
    diff = np.asarray(positions_m) - np.asarray(slots_m)[np.asarray(perm)]
    return float(np.einsum("ij,ij->", diff, diff))


def _assign_block(
    positions: FloatArray,
    slots: FloatArray,
    drones: IntArray,
    targets: IntArray,
    perm: IntArray,
    exact_limit: int,
) -> None:
    if drones.size <= exact_limit:
        cost = cdist(positions[drones], slots[targets], "sqeuclidean")
        rows, cols = linear_sum_assignment(cost)
        perm[drones[rows]] = targets[cols]
        return
    both = np.concatenate([positions[drones], slots[targets]])
    axis = int(np.argmax(np.ptp(both, axis=0)))
    half = drones.size // 2
    drone_order = drones[np.argsort(positions[drones, axis], kind="stable")]
    target_order = targets[np.argsort(slots[targets, axis], kind="stable")]
    _assign_block(positions, slots, drone_order[:half], target_order[:half], perm, exact_limit)
    _assign_block(positions, slots, drone_order[half:], target_order[half:], perm, exact_limit)
