"""Close pairs of drones reused across control ticks: a Verlet neighbour list (paper III.D).

The controller needs, every tick, the pairs of reference points closer than a radius ``R``
(repulsion, right-hand rule, safety filter). Building a k-d tree and querying it costs about
3 ms at 10 000 drones; the points move at most ``max_speed_mps / control_rate_hz`` (2 cm) per
tick. So the list keeps the *candidate* pairs closer than ``R_built = R + skin_m`` from the last
query and, each tick, only measures those candidates again. This is exact, not an approximation:
if no point has moved more than ``delta`` since the query, every pair's distance changed by at
most ``2 delta``, so a pair now closer than ``R`` was closer than ``R + 2 delta`` then; while
``R + 2 delta <= R_built`` every such pair is among the candidates. When that fails (points
moved too far, the radius grew, or the number of points changed) the tree is queried again.

Obstacle points can move freely between ticks, so with obstacles the pairs are found from a
fresh tree every tick (:func:`swarmpaint.swarm.potentials.neighbour_pairs`).
"""

from __future__ import annotations

import logging

import numpy as np
import numpy.typing as npt

from swarmpaint.swarm import pair_kernels, potentials
from swarmpaint.swarm.potentials import Pairs

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

log = logging.getLogger(__name__)

DEFAULT_SKIN_M = 0.15


class NeighbourList:
    """Pairs of points closer than a radius, from candidates kept between calls (see module doc).

    ``skin_m`` [m] is how much farther than asked the candidates reach: a larger skin means
    fewer tree queries but more candidates to measure each call.
    """

    def __init__(self, skin_m: float = DEFAULT_SKIN_M) -> None:
        self.skin_m = skin_m
        self._anchor: FloatArray | None = None
        self._radius_m = 0.0
        self._i: IntArray = np.zeros(0, np.intp)
        self._j: IntArray = np.zeros(0, np.intp)
        self.queries = 0

    def clear(self) -> None:
        """Forget the candidates; the next call queries the tree."""
        self._anchor = None

    def pairs(
        self, positions_m: FloatArray, radius_m: float, obstacles_m: FloatArray | None = None
    ) -> Pairs:
        """Drone-drone (and drone-obstacle) pairs closer than ``radius_m``, as ``neighbour_pairs``."""
        if obstacles_m is not None and obstacles_m.shape[0] > 0:
            return potentials.neighbour_pairs(positions_m, radius_m, obstacles_m)
        if not self._still_valid(positions_m, radius_m):
            self._query(positions_m, radius_m + self.skin_m)
        return self._measure(positions_m, radius_m)

    def _still_valid(self, positions_m: FloatArray, radius_m: float) -> bool:
        """True while the candidates are sure to hold every pair closer than ``radius_m``."""
        if self._anchor is None or self._anchor.shape != positions_m.shape:
            return False
        moved = positions_m - self._anchor
        max_move_m = float(np.sqrt(np.max(np.einsum("ij,ij->i", moved, moved), initial=0.0)))
        return radius_m + 2.0 * max_move_m <= self._radius_m

    def _query(self, positions_m: FloatArray, radius_m: float) -> None:
        _, self._i, self._j = potentials.tree_pairs(positions_m, radius_m)
        self._anchor, self._radius_m = positions_m.copy(), radius_m
        self.queries += 1
        log.debug("neighbour list: %d candidate pairs within %.2f m", self._i.size, radius_m)

    def _measure(self, positions_m: FloatArray, radius_m: float) -> Pairs:
        """The candidates closer than ``radius_m`` now (``<=``, like ``query_pairs``)."""
        return Pairs(*pair_kernels.measure_pairs(positions_m, self._i, self._j, radius_m))

    def min_distance_m(self, positions_m: FloatArray, radius_m: float) -> float:
        """The smallest distance of a pair closer than ``radius_m``; ``inf`` when there is none.

        Only squared lengths of the candidates are computed (no unit vectors, no copies).
        """
        if not self._still_valid(positions_m, radius_m):
            self._query(positions_m, radius_m + self.skin_m)
        if self._i.size == 0:
            return float("inf")
        least = float(np.sqrt(np.min(self._offsets(positions_m)[1])))
        return least if least <= radius_m else float("inf")

    def _offsets(self, positions_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Candidate offsets ``points[j] - points[i]`` ``(p, 3)`` and their squared lengths."""
        diff = potentials.gather(positions_m, self._j)
        diff -= potentials.gather(positions_m, self._i)
        return diff, np.einsum("ij,ij->i", diff, diff)
