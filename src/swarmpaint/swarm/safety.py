"""Safety measures of a swarm: geofence box, minimum separation, close pairs (paper III.D).

The geofence is the flight zone inset by ``zone.margin_m`` on the four walls and the ceiling; its
floor is the ground (z = 0) so that drones can land. Separations use a k-d tree
(:class:`scipy.spatial.cKDTree`), so they cost O(n log n), never all pairs.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.processing import geofence_box

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def geofence_bounds(zone: ZoneConfig) -> tuple[FloatArray, FloatArray]:
    """Lower and upper corners ``(3,)`` [m] of the box no setpoint may leave.

    The drawn paths' box (:func:`~swarmpaint.trajectory.processing.geofence_box`) with its floor
    lowered to the ground.
    """
    lo, hi = geofence_box(zone)
    lo[2] = 0.0
    return lo, hi


def outside_geofence(
    positions_m: npt.ArrayLike, zone: ZoneConfig, tol_m: float = 1e-9
) -> BoolArray:
    """``(n,)`` True where a position is outside the geofence by more than ``tol_m``."""
    positions = _as_positions(positions_m)
    lo, hi = geofence_bounds(zone)
    outside: BoolArray = np.any((positions < lo - tol_m) | (positions > hi + tol_m), axis=1)
    return outside


def min_separation_m(positions_m: npt.ArrayLike) -> float:
    """Smallest distance [m] between any two drones; ``inf`` for fewer than two."""
    positions = _as_positions(positions_m)
    if positions.shape[0] < 2:
        return float("inf")
    distances, _ = cKDTree(positions).query(positions, k=2)
    return float(np.min(distances[:, 1]))


def count_close_pairs(positions_m: npt.ArrayLike, distance_m: float) -> int:
    """Number of unordered pairs of drones strictly closer than ``distance_m``."""
    positions = _as_positions(positions_m)
    if positions.shape[0] < 2 or distance_m <= 0:
        return 0
    radius = float(np.nextafter(distance_m, 0.0))
    pairs = cKDTree(positions).query_pairs(radius, output_type="ndarray")
    return int(pairs.shape[0])


def _as_positions(positions_m: npt.ArrayLike) -> FloatArray:
    positions = np.asarray(positions_m, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise InputDataError(f"positions must have shape (n, 3) [m], got {positions.shape}")
    return positions
