"""Formation shapes for n drones: slot positions set by centre, spacing and rotation (paper III.A).

The formation mode of the paper lets the operator pick a shape by gesture and move, spread and turn
it with the hand. Every shape here is laid out in the horizontal plane at the centre's height, its
slots' mean at ``center_m``, then turned about the vertical axis through the centre by
``rotation_rad`` (counter-clockwise seen from above, x towards y).

Shapes, with ``s = spacing_m``:

* ``line``: n slots along x, neighbours ``s`` apart.
* ``triangle``: a filled triangular lattice of rows with 1, 2, 3, ... slots, apex towards +y;
  every slot is ``s`` from its lattice neighbours; a last partial row fills the middle of its row.
* ``square``: a hollow square of side ``ceil(n / 4) s``: its perimeter lattice has ``4 ceil(n / 4)``
  points ``s`` apart, corners included; n of them are taken, evenly spread, so with n a multiple of
  4 every one is a slot, and otherwise a few gaps are ``2 s`` (or ``s sqrt(2)`` across a corner);
  two drones take opposite corners of a square of side ``s``.
* ``circle``: n slots on a circle whose chord between neighbours is ``s``.
* ``grid``: a filled square lattice with ``ceil(sqrt(n))`` columns, rows ``s`` apart; a last
  partial row fills the middle of its row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from swarmpaint.errors import InputDataError

FloatArray = npt.NDArray[np.float64]


class Shape(StrEnum):
    """The formation shapes the operator can choose."""

    LINE = "line"
    TRIANGLE = "triangle"
    SQUARE = "square"
    CIRCLE = "circle"
    GRID = "grid"


@dataclass(frozen=True, eq=False)
class Figure:
    """A formation of a figure the operator drew (issue 12): one slot per drone, given as
    ``unit_m`` ``(n, 3)``, the slots' offsets from their mean at spacing 1 (the nearest two
    slots 1 apart). Like a shape, it is scaled by the spacing and turned about the vertical
    axis; unlike the shapes it may stand upright (a figure drawn on the camera view lies in the
    x-z plane, facing the camera)."""

    unit_m: FloatArray
    label: str = "figure"

    def __str__(self) -> str:
        return self.label

    @classmethod
    def from_slots(cls, slots_m: npt.ArrayLike, label: str = "figure") -> tuple[Figure, float]:
        """The figure of slots ``(n, 3)`` [m] and the spacing [m] that gives them back."""
        slots = np.asarray(slots_m, dtype=np.float64)
        if slots.ndim != 2 or slots.shape[1] != 3 or not np.all(np.isfinite(slots)):
            raise InputDataError(f"figure slots must be finite (n, 3) metres, got {slots.shape}")
        spacing = nearest_spacing(slots)
        if not spacing > 0:
            raise InputDataError("a figure needs two or more distinct slots")
        return cls((slots - slots.mean(axis=0)) / spacing, label), spacing


Layout = Shape | Figure
"""What a formation is laid out by: a named shape, or a drawn figure."""


def as_layout(shape: Layout | str) -> Layout:
    """``shape`` as a :class:`Shape` (InputDataError naming the shapes if unknown) or the figure."""
    return shape if isinstance(shape, Figure) else _parse_shape(shape)


def nearest_spacing(slots_m: FloatArray) -> float:
    """The smallest distance between two of ``slots_m`` [m] (k-d tree; inf for one slot)."""
    if len(slots_m) < 2:
        return math.inf
    distances, _ = cKDTree(slots_m).query(slots_m, k=2)
    return float(distances[:, 1].min())


def formation_slots(
    shape: Layout | str,
    n: int,
    center_m: npt.ArrayLike,
    spacing_m: float,
    rotation_rad: float = 0.0,
) -> FloatArray:
    """Slot positions ``(n, 3)`` [m; world frame] of ``shape`` for ``n`` drones.

    The slots of a shape lie in the horizontal plane at ``center_m[2]``, their mean at
    ``center_m``, rotated by ``rotation_rad`` about the vertical axis; neighbouring slots are
    ``spacing_m`` apart. A :class:`Figure` keeps its own heights, scaled by ``spacing_m``.
    """
    center = np.asarray(center_m, dtype=np.float64)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise InputDataError(f"formation centre must be 3 finite numbers [m], got {center_m!r}")
    if n < 1:
        raise InputDataError(f"a formation needs at least one drone, got n = {n}")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise InputDataError(f"formation spacing must be a positive number [m], got {spacing_m!r}")
    if not math.isfinite(rotation_rad):
        raise InputDataError(f"formation rotation must be finite [rad], got {rotation_rad!r}")
    if isinstance(shape, Figure):
        if len(shape.unit_m) != n:
            raise InputDataError(f"the {shape} has {len(shape.unit_m)} slots, not {n}")
        offsets = shape.unit_m * spacing_m
    else:
        planar = _LAYOUTS[_parse_shape(shape)](n) * spacing_m
        offsets = np.column_stack([planar - planar.mean(axis=0), np.zeros(n)])
    cos, sin = math.cos(rotation_rad), math.sin(rotation_rad)
    slots = np.empty((n, 3))
    slots[:, :2] = offsets[:, :2] @ np.array([[cos, sin], [-sin, cos]]) + center[:2]
    slots[:, 2] = offsets[:, 2] + center[2]
    return slots


def _parse_shape(shape: Shape | str) -> Shape:
    try:
        return Shape(shape)
    except ValueError:
        names = ", ".join(s.value for s in Shape)
        raise InputDataError(f"unknown formation shape {shape!r}; choose one of {names}") from None


def _line(n: int) -> FloatArray:
    return np.column_stack([np.arange(n, dtype=np.float64), np.zeros(n)])


def _row_columns(counts: npt.NDArray[np.intp], widths: npt.NDArray[np.intp]) -> FloatArray:
    """Row and lattice column of each slot when row r holds counts[r] slots centred among widths[r]."""
    row_of = np.repeat(np.arange(counts.size), counts)
    first = np.cumsum(counts) - counts
    index_in_row = np.arange(row_of.size) - first[row_of]
    column = index_in_row + (widths[row_of] - counts[row_of]) // 2
    return np.column_stack([row_of, column]).astype(np.float64)


def _triangle(n: int) -> FloatArray:
    rows = math.ceil((math.sqrt(8 * n + 1) - 1) / 2 - 1e-9)
    capacity = np.arange(1, rows + 1)
    counts = np.minimum(capacity, n - (np.cumsum(capacity) - capacity))
    row, column = _row_columns(counts, capacity).T
    return np.column_stack([column - row / 2.0, -row * (math.sqrt(3.0) / 2.0)])


def _grid(n: int) -> FloatArray:
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    counts = np.full(rows, cols)
    counts[-1] = n - cols * (rows - 1)
    row, column = _row_columns(counts, np.full(rows, cols)).T
    return np.column_stack([column, -row])


def _circle(n: int) -> FloatArray:
    if n == 1:
        return np.zeros((1, 2))
    radius = 0.5 / math.sin(math.pi / n)
    angle = 2.0 * math.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(angle), np.sin(angle)])


def _square(n: int) -> FloatArray:
    side = max(1, math.ceil(n / 4))
    lattice = np.floor(np.arange(n) * (4 * side / n)).astype(np.intp)
    edge, along = np.divmod(lattice, side)
    corners = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    directions = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    slots: FloatArray = corners[edge] + along[:, None] * directions[edge]
    return slots


_LAYOUTS = {
    Shape.LINE: _line,
    Shape.TRIANGLE: _triangle,
    Shape.SQUARE: _square,
    Shape.CIRCLE: _circle,
    Shape.GRID: _grid,
}
