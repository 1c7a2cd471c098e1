"""Messages of the trajectory stage: a timed path in the world frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError

MAX_PATH_POINTS = 5000
"""Most samples a drawn path holds, however it is drawn: the operator screen refuses longer mouse
paths, and :class:`~swarmpaint.trajectory.editing.DrawnPath` thins a longer hand drawing to this
many. 5000 samples are nearly three minutes of drawing at 30 fps, and processing them stays a few
milliseconds."""


@dataclass(frozen=True)
class TimedPath:
    """Points to pass through and when: ``t_s`` is ``(n,)`` increasing, ``points_m`` ``(n, 3)``.

    World frame: x right, y away from the operator, z up; metres and seconds.
    """

    t_s: npt.NDArray[np.float64]
    points_m: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        t, p = np.asarray(self.t_s), np.asarray(self.points_m)
        if t.ndim != 1 or p.shape != (t.size, 3):
            raise InputDataError(
                f"TimedPath needs t_s (n,) and points_m (n, 3), got {t.shape}, {p.shape}"
            )
        if t.size == 0 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise InputDataError("TimedPath needs at least one point and only finite values")
        if np.any(np.diff(t) <= 0):
            raise InputDataError("TimedPath times must increase strictly")

    @property
    def duration_s(self) -> float:
        """Time from the first point to the last."""
        return float(self.t_s[-1] - self.t_s[0])

    def position_at(self, t_s: float) -> npt.NDArray[np.float64]:
        """Linearly interpolated position at ``t_s``, clamped to the ends; shape ``(3,)``."""
        return np.array([np.interp(t_s, self.t_s, self.points_m[:, k]) for k in range(3)])
