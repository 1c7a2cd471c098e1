"""Where drones start: a grid on the floor, centred in the flight zone, inside the geofence."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import ConfigError


def floor_grid(n: int, zone: ZoneConfig, spacing_m: float) -> npt.NDArray[np.float64]:
    """``(n, 3)`` start positions on the floor (z = 0), ``spacing_m`` apart, row by row.

    The grid's aspect follows the zone's; raises ConfigError when it does not fit inside the
    geofence (walls inset by ``zone.margin_m``).
    """
    if n < 1:
        raise ConfigError(f"need at least one drone, got n = {n}")
    width_m = zone.size_x_m - 2 * zone.margin_m
    depth_m = zone.size_y_m - 2 * zone.margin_m
    cols_max = math.floor(width_m / spacing_m + 1e-9) + 1
    rows_max = math.floor(depth_m / spacing_m + 1e-9) + 1
    if cols_max * rows_max < n:
        raise ConfigError(
            f"{n} drones at {spacing_m} m spacing do not fit on the geofence floor of "
            f"{width_m:.2f} m x {depth_m:.2f} m (room for {cols_max} x {rows_max}): enlarge "
            "zone.size_x_m / zone.size_y_m or use fewer drones (vehicle.floor_spacing_m may not "
            "go below swarm.safety_distance_m: drones that start closer are refused)"
        )
    square_cols = math.ceil(math.sqrt(n * width_m / depth_m))
    cols = max(1, min(n, cols_max, max(square_cols, math.ceil(n / rows_max))))
    rows = math.ceil(n / cols)
    index = np.arange(n)
    x_m = (index % cols - (cols - 1) / 2) * spacing_m
    y_m = (index // cols - (rows - 1) / 2) * spacing_m
    return np.column_stack([x_m, y_m, np.zeros(n)])
