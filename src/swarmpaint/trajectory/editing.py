"""The path being drawn in drawing mode: strokes, pen up/down, eraser, clear (paper III.A, Fig. 3).

A :class:`DrawnPath` collects fingertip samples (screen pixels, time, optional palm size) into
strokes: ``pen_down`` starts a stroke, ``append`` adds to it, ``pen_up`` ends it. ``erase_near``
removes the samples within a radius and splits a stroke where it cuts through it. ``to_arrays``
joins the strokes in drawing order for :func:`~swarmpaint.trajectory.processing.process_path`.

The path holds at most ``max_points`` samples (:data:`~swarmpaint.trajectory.types.MAX_PATH_POINTS`,
the same cap as a mouse path from the operator screen), however long the pen stays down. It is
thinned evenly rather than cut off, so a long drawing still runs from where it was started to
where the pen is now: when a new sample would pass the cap, every stroke drops every second sample
(keeping its first and last) and from then on only every ``stride``-th new sample is kept (the
stride doubles at each thinning), with the newest sample always held as the stroke's end until
the next kept one replaces it. All samples stay equally spaced in frames, at worst twice as far
apart as the cap needs. Only when thinning cannot make room (more than half the cap in strokes of
one or two samples) is a new sample refused, with a warning in the log.

A stroke can be replaced by a fitted shape (:meth:`DrawnPath.replace_stroke`, shape assist): the
shape's points take the stroke's place, timed from the stroke's first to its last sample in
proportion to the distance along the shape. Such a stroke is *exact* (:attr:`DrawnPath.exact_starts`):
processing flies it as it is, unsmoothed, and thinning leaves it whole, so its corners stay.
Every change to the samples counts in :attr:`DrawnPath.revision`, so that something computed from
the path (a shape suggestion) can tell that the path has changed since.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarmpaint.config import ScreenConfig
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.types import MAX_PATH_POINTS

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


@dataclass
class _Stroke:
    """Samples of one stroke: rows of (t_s, x_px, y_px, palm_px); palm is NaN when unknown."""

    rows: list[tuple[float, float, float, float]] = field(default_factory=list)
    shape: str | None = None
    """The kind of fitted shape these rows are (exact: never smoothed or thinned), or None."""

    def array(self) -> Array:
        return np.asarray(self.rows, dtype=np.float64).reshape(-1, 4)

    def halve(self) -> None:
        """Keep every second sample, the first and the last included; a fitted shape stays whole."""
        if self.shape is not None:
            return
        kept = self.rows[::2]
        if self.rows and len(self.rows) % 2 == 0:
            kept.append(self.rows[-1])
        self.rows = kept


class DrawnPath:
    """Mutable editor of a drawn path; ``screen`` (optional) clips appended points onto it.

    At most ``max_points`` samples are held: longer drawings are thinned evenly (module docstring).
    """

    def __init__(
        self, screen: ScreenConfig | None = None, max_points: int = MAX_PATH_POINTS
    ) -> None:
        if max_points < 4:
            raise InputDataError(
                f"a drawn path needs room for at least 4 samples, got {max_points}"
            )
        self._screen = screen
        self._max_points = max_points
        self._strokes: list[_Stroke] = []
        self._pen_down = False
        self._stride = 1
        """Keep one new sample in this many (doubles at each thinning)."""
        self._since_kept = 0
        """Samples of the current stroke since its last one on the stride."""
        self._tail_provisional = False
        """Whether the current stroke's last sample is off the stride, to be replaced."""
        self.revision = 0
        """Counts every change to the samples: added, erased, replaced or cleared (lifting or
        putting down the pen alone changes nothing)."""

    @property
    def is_pen_down(self) -> bool:
        """Whether ``append`` currently adds to a stroke."""
        return self._pen_down

    def pen_down(self) -> None:
        """Start a new stroke (no-op when the pen is already down)."""
        if not self._pen_down:
            self._start_stroke()
            self._pen_down = True

    def _start_stroke(self) -> None:
        self._strokes.append(_Stroke())
        self._since_kept = 0
        self._tail_provisional = False

    def pen_up(self) -> bool:
        """End the current stroke (its newest sample stays its end); an empty stroke is dropped.

        Returns True when a stroke with samples was ended (the pen was down and drew).
        """
        ended = self._pen_down and bool(self._strokes) and bool(self._strokes[-1].rows)
        self._pen_down = False
        self._tail_provisional = False
        self._strokes = [s for s in self._strokes if s.rows]
        return ended

    def append(self, x_px: float, y_px: float, t_s: float, palm_px: float | None = None) -> None:
        """Add a sample to the current stroke; ignored while the pen is up.

        Past the cap the path is thinned first (module docstring). Raises
        :class:`InputDataError` for non-finite values or a time not after the last sample.
        """
        if not self._pen_down:
            return
        values = (x_px, y_px, t_s) + (() if palm_px is None else (palm_px,))
        if not all(math.isfinite(v) for v in values):
            raise InputDataError(f"drawn sample ({x_px}, {y_px}) at t = {t_s} s is not finite")
        last = self.last_time_s
        if last is not None and t_s <= last:
            raise InputDataError(
                f"drawn sample at t = {t_s} s is not after the last one ({last} s)"
            )
        if self._screen is not None:
            x_px = min(max(x_px, 0.0), float(self._screen.width_px))
            y_px = min(max(y_px, 0.0), float(self._screen.height_px))
        palm = np.nan if palm_px is None else float(palm_px)
        self._keep((float(t_s), float(x_px), float(y_px), palm))

    def _keep(self, row: tuple[float, float, float, float]) -> None:
        """Put ``row`` at the end of the current stroke, on the stride or as its provisional end."""
        if not self._tail_provisional and len(self) >= self._max_points:
            self._thin()
            if not self._tail_provisional and len(self) >= self._max_points:
                log.warning(
                    "drawn path full (%d samples in %d strokes): sample refused; clear the path",
                    len(self),
                    len(self._strokes),
                )
                return
        rows = self._strokes[-1].rows
        self.revision += 1
        if self._tail_provisional:
            rows[-1] = row
        else:
            rows.append(row)
        self._since_kept += 1
        self._tail_provisional = len(rows) > 1 and self._since_kept < self._stride
        if not self._tail_provisional:
            self._since_kept = 0

    def _thin(self) -> None:
        """Halve every stroke and double the stride, keeping the current stroke on its stride."""
        rows = self._strokes[-1].rows
        last_on_stride = len(rows) - 1 - int(self._tail_provisional)
        if last_on_stride > 0 and last_on_stride % 2:  # it goes: count from the one before it
            self._since_kept += self._stride
        for stroke in self._strokes:
            stroke.halve()
        self._stride *= 2
        self._tail_provisional = self._since_kept > 0

    @property
    def last_time_s(self) -> float | None:
        """Time of the newest sample, or None when empty."""
        for stroke in reversed(self._strokes):
            if stroke.rows:
                return stroke.rows[-1][0]
        return None

    def erase_near(self, x_px: float, y_px: float, radius_px: float) -> int:
        """Remove samples within ``radius_px`` of the point; returns how many were removed.

        A stroke cut in the middle becomes two strokes; strokes left empty disappear. With the pen
        down, later samples start a new stroke.
        """
        removed = 0
        kept: list[_Stroke] = []
        for stroke in self._strokes:
            rows = stroke.array()
            near = np.hypot(rows[:, 1] - x_px, rows[:, 2] - y_px) <= radius_px
            removed += int(near.sum())
            parts = _runs(rows, ~near)
            kept += [_Stroke([tuple(r) for r in part], stroke.shape) for part in parts]
        self._strokes = kept
        self.revision += int(removed > 0)
        if self._pen_down:
            self._start_stroke()
        return removed

    def clear(self) -> None:
        """Remove every stroke (the pen state stays); the next drawing is kept whole again."""
        self._strokes = []
        self._stride = 1
        self.revision += 1
        if self._pen_down:
            self._start_stroke()

    @property
    def strokes(self) -> list[Array]:
        """Each non-empty stroke's points ``(k, 2)`` [px], in drawing order."""
        return [s.array()[:, 1:3] for s in self._strokes if s.rows]

    @property
    def shapes(self) -> list[str | None]:
        """Each non-empty stroke's fitted shape kind, or None where it is drawn by hand."""
        return [s.shape for s in self._strokes if s.rows]

    @property
    def exact_starts(self) -> list[int]:
        """Index in :meth:`to_arrays` of the first sample of each fitted (exact) stroke."""
        return [i for i, k in zip(self.stroke_starts, self.shapes, strict=True) if k is not None]

    def stroke_arrays(self, index: int) -> tuple[Array, Array, Array]:
        """``(t_s (k,), points_px (k, 2), palm_px (k,))`` of stroke ``index`` (palm NaN if unknown)."""
        rows = self._stroke(index).array()
        return rows[:, 0], rows[:, 1:3], rows[:, 3]

    def replace_stroke(self, index: int, points_px: npt.ArrayLike, shape: str) -> None:
        """Put the fitted ``shape`` ``points_px`` ``(m, 2)`` in the place of stroke ``index``.

        The new samples run from the stroke's first time to its last, spread in proportion to the
        distance along the new points (so the path's timing sees an even pen), and take the palm
        size found at the same fraction of the old stroke's length. Raises
        :class:`InputDataError` for fewer than 2 finite points, or when the path has no room.
        """
        stroke = self._stroke(index)
        new = _without_repeats(np.asarray(points_px, dtype=np.float64))
        if new.ndim != 2 or new.shape[1] != 2 or len(new) < 2 or not np.all(np.isfinite(new)):
            raise InputDataError(f"a fitted shape needs finite (m >= 2, 2) points, got {new.shape}")
        if len(self) - len(stroke.rows) + len(new) > self._max_points:
            raise InputDataError(
                f"the fitted {shape} ({len(new)} points) does not fit in the drawn path "
                f"({self._max_points} samples at most): clear the path"
            )
        old = stroke.array()
        t = _spread(old[0, 0], old[-1, 0], _fractions(new))
        palm = np.interp(_fractions(new), _fractions(old[:, 1:3]), old[:, 3])
        stroke.rows = [tuple(r) for r in np.column_stack([t, new, palm]).tolist()]
        stroke.shape = shape
        self.revision += 1

    def _stroke(self, index: int) -> _Stroke:
        strokes = [s for s in self._strokes if s.rows]
        if not -len(strokes) <= index < len(strokes):
            raise InputDataError(f"no stroke {index}: the path has {len(strokes)} strokes")
        return strokes[index]

    @property
    def is_empty(self) -> bool:
        """True when no sample is left."""
        return not any(s.rows for s in self._strokes)

    @property
    def stroke_starts(self) -> list[int]:
        """Index in :meth:`to_arrays` of each stroke's first sample (for ``process_path``)."""
        lengths = [len(s.rows) for s in self._strokes if s.rows]
        return [int(i) for i in np.cumsum([0, *lengths[:-1]])] if lengths else []

    def __len__(self) -> int:
        return sum(len(s.rows) for s in self._strokes)

    def to_arrays(self) -> tuple[Array, Array, Array | None]:
        """``(t_s (n,), points_px (n, 2), palm_px (n,) or None)`` of all strokes joined in order.

        ``palm_px`` is None unless every sample has a palm size.
        """
        rows = np.concatenate([s.array() for s in self._strokes] + [np.zeros((0, 4))])
        palm = rows[:, 3]
        has_palm = palm.size > 0 and bool(np.all(np.isfinite(palm)))
        return rows[:, 0], rows[:, 1:3], (palm if has_palm else None)


def _without_repeats(points: Array) -> Array:
    """``points`` without a point equal to the one before it (they would share a time)."""
    if points.ndim != 2 or len(points) < 2:
        return points
    moved = np.concatenate([[True], np.any(np.diff(points, axis=0) != 0, axis=1)])
    kept: Array = points[moved]
    return kept


def _fractions(points: Array) -> Array:
    """Distance along ``points`` ``(n, 2)`` as a fraction 0..1 of its length (even steps if none)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(points))


def _spread(t0_s: float, t1_s: float, fractions: Array) -> Array:
    """Times from ``t0_s`` to ``t1_s`` at ``fractions`` 0..1 (a single-time stroke gets 1 ms a
    point), nudged by the least amount where two would round to the same time."""
    span = t1_s - t0_s if t1_s > t0_s else 1e-3 * len(fractions)
    t = t0_s + span * fractions
    for i in range(1, len(t)):
        if t[i] <= t[i - 1]:
            t[i] = np.nextafter(t[i - 1], np.inf)
    return t


def _runs(rows: Array, keep: npt.NDArray[np.bool_]) -> list[Array]:
    """The maximal runs of consecutive rows where ``keep`` is true."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    return [rows[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True)]
