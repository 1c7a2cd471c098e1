"""Safety measures of a swarm: geofence box, minimum separation, close pairs (paper III.D).

The geofence is the flight zone inset by ``zone.margin_m`` on the four walls and the ceiling; its
floor is the ground (z = 0) so that drones can land. Goals (hover, formation, hand and path goals)
stay inside a smaller box, :func:`goal_bounds`: the geofence inset again by ``swarm.goal_margin_m``
plus the braking distance at the goal's speed, so that a drone holding or braking towards its goal
is never on the fence. Separations use a k-d tree
(:class:`scipy.spatial.cKDTree`), so they cost O(n log n), never all pairs.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from swarmpaint.config import Config, ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.neighbours import NeighbourList
from swarmpaint.trajectory.processing import braking_inset_m, geofence_box, inset_box

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

MIN_FLIGHT_HEIGHT_M = 0.3
"""Lowest height [m] a hover, formation or path goal may have."""


def geofence_bounds(zone: ZoneConfig) -> tuple[FloatArray, FloatArray]:
    """Lower and upper corners ``(3,)`` [m] of the box no setpoint may leave.

    The drawn paths' box (:func:`~swarmpaint.trajectory.processing.geofence_box`) with its floor
    lowered to the ground.
    """
    lo, hi = geofence_box(zone)
    lo[2] = 0.0
    return lo, hi


def goal_bounds(cfg: Config, speed_mps: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Lower and upper corners ``(3,)`` [m] of the box every flight goal is clamped into.

    The geofence inset by :func:`~swarmpaint.trajectory.processing.braking_inset_m` at
    ``speed_mps`` (the goal margin plus the braking distance), its floor at MIN_FLIGHT_HEIGHT_M
    (or the box's centre height, in a zone too low for it).
    """
    lo, hi = inset_box(*geofence_box(cfg.zone), braking_inset_m(cfg, speed_mps))
    lo[2] = min(max(lo[2], MIN_FLIGHT_HEIGHT_M), hi[2])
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


def layout_problems(positions_m: npt.ArrayLike, cfg: Config) -> list[str]:
    """The pre-flight check of where drones stand: one line per drone outside the geofence and
    one for the closest pair when it is nearer than ``swarm.safety_distance_m`` plus its margin."""
    positions = _as_positions(positions_m)
    lines = [
        f"drone {i} at ({', '.join(f'{c:.2f}' for c in positions[i])}) m is outside the "
        "geofence: move it into the zone"
        for i in np.flatnonzero(outside_geofence(positions, cfg.zone, tol_m=0.02))
    ]
    least_m = cfg.swarm.safety_distance_m + cfg.swarm.safety_margin_m
    if positions.shape[0] >= 2:
        distances, index = cKDTree(positions).query(positions, k=2)
        i = int(np.argmin(distances[:, 1]))
        if distances[i, 1] < least_m - 1e-9:
            j = int(index[i, 1])
            lines.append(
                f"drones {min(i, j)} and {max(i, j)} are {distances[i, 1]:.2f} m apart, closer "
                f"than the {least_m:.2f} m safety distance plus margin: move them apart"
            )
    return lines


GROWTH = 1.25
"""A :class:`SeparationMonitor` resized takes this times the smallest distance found."""


class SeparationMonitor:
    """The exact minimum separation of a swarm, tick after tick, without a k-d tree per tick.

    A :class:`~swarmpaint.swarm.neighbours.NeighbourList` keeps the pairs closer than
    ``radius_m`` between calls and only re-measures them (the tree is queried again when drones
    have moved too far); their smallest distance is the swarm's when it is below ``radius_m``.
    A swarm with no two drones that close is measured with :func:`min_separation_m`, and the
    radius grows past what was found, so a sparse swarm does not pay for a tree every tick; it
    shrinks back (never below ``radius_m`` as given) once the swarm is dense again.
    """

    def __init__(self, radius_m: float = 1.0) -> None:
        self._least_radius_m = radius_m
        self._resize(radius_m)

    def _resize(self, radius_m: float) -> None:
        self.radius_m = radius_m
        self._pairs = NeighbourList(skin_m=0.25 * radius_m)

    def __call__(self, positions_m: FloatArray) -> float:
        """Smallest distance [m] between any two of ``positions_m`` ``(n, 3)``; ``inf`` for one."""
        if positions_m.shape[0] < 2:
            return float("inf")
        least_m = self._pairs.min_distance_m(positions_m, self.radius_m)
        if not np.isfinite(least_m):
            least_m = min_separation_m(positions_m)
            if np.isfinite(least_m) and least_m > 0:
                self._resize(GROWTH * least_m)
        elif least_m * 2 * GROWTH < self.radius_m and self.radius_m > self._least_radius_m:
            self._resize(max(self._least_radius_m, GROWTH * least_m))
        return least_m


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
