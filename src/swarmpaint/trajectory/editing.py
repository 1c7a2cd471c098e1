"""The path being drawn in drawing mode: strokes, pen up/down, eraser, clear (paper III.A, Fig. 3).

A :class:`DrawnPath` collects fingertip samples (screen pixels, time, optional palm size) into
strokes: ``pen_down`` starts a stroke, ``append`` adds to it, ``pen_up`` ends it. ``erase_near``
removes the samples within a radius and splits a stroke where it cuts through it. ``to_arrays``
joins the strokes in drawing order for :func:`~swarmpaint.trajectory.processing.process_path`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarmpaint.config import ScreenConfig
from swarmpaint.errors import InputDataError

Array = npt.NDArray[np.float64]


@dataclass
class _Stroke:
    """Samples of one stroke: rows of (t_s, x_px, y_px, palm_px); palm is NaN when unknown."""

    rows: list[tuple[float, float, float, float]] = field(default_factory=list)

    def array(self) -> Array:
        return np.asarray(self.rows, dtype=np.float64).reshape(-1, 4)


class DrawnPath:
    """Mutable editor of a drawn path; ``screen`` (optional) clips appended points onto it."""

    def __init__(self, screen: ScreenConfig | None = None) -> None:
        self._screen = screen
        self._strokes: list[_Stroke] = []
        self._pen_down = False

    @property
    def is_pen_down(self) -> bool:
        """Whether ``append`` currently adds to a stroke."""
        return self._pen_down

    def pen_down(self) -> None:
        """Start a new stroke (no-op when the pen is already down)."""
        if not self._pen_down:
            self._strokes.append(_Stroke())
            self._pen_down = True

    def pen_up(self) -> None:
        """End the current stroke; an empty stroke is dropped."""
        self._pen_down = False
        self._strokes = [s for s in self._strokes if s.rows]

    def append(self, x_px: float, y_px: float, t_s: float, palm_px: float | None = None) -> None:
        """Add a sample to the current stroke; ignored while the pen is up.

        Raises :class:`InputDataError` for non-finite values or a time not after the last sample.
        """
        if not self._pen_down:
            return
        values = (x_px, y_px, t_s) + (() if palm_px is None else (palm_px,))
        if not all(np.isfinite(v) for v in values):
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
        self._strokes[-1].rows.append((float(t_s), float(x_px), float(y_px), palm))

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
            kept += [_Stroke([tuple(r) for r in part]) for part in _runs(rows, ~near)]
        if self._pen_down:
            kept.append(_Stroke())
        self._strokes = kept
        return removed

    def clear(self) -> None:
        """Remove every stroke (the pen state stays)."""
        self._strokes = [_Stroke()] if self._pen_down else []

    @property
    def strokes(self) -> list[Array]:
        """Each non-empty stroke's points ``(k, 2)`` [px], in drawing order."""
        return [s.array()[:, 1:3] for s in self._strokes if s.rows]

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


def _runs(rows: Array, keep: npt.NDArray[np.bool_]) -> list[Array]:
    """The maximal runs of consecutive rows where ``keep`` is true."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    return [rows[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True)]
