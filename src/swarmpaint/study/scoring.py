"""Scores of the study's trials (paper IV.A Table I, IV.B Table II), as docs/user-study.md states.

Tracing: the scored path (the flown path: the swarm's centroid at every control tick while the
path clock runs; for a trial with no flight, the processed path) is resampled every
:data:`RESAMPLE_M` of arc length, and each sample's distance to the ground-truth polyline (closed
for the built-in patterns) is taken: ``max_error_m`` is their maximum, ``mean_error_m`` their
mean, ``rmse_m`` the square root of the mean of their squares. ``time_s`` runs from the first
pen-down to the last pen-up of the drawing.

Targeting: drones are assigned to targets by the assignment of least total distance
(``scipy.optimize.linear_sum_assignment``); each drone's error is the horizontal (x, y) distance
from its final position (at the thumbs up, or when time ran out) to its target. The formation
error is the mean over drones (stored as ``mean_error_m``, the largest as ``max_error_m``);
``centroid_error_m`` is the horizontal distance between the drones' centroid and the targets'.

The built-in patterns (:func:`pattern_polyline`) lie in the vertical x-z plane, centred
:data:`PATTERN_CENTER_M` (1 m above the floor at the zone's centre), as the tracing model draws
them: square ``size x size``, circle ``size`` across, triangle ``size`` wide at the base and
``size`` high, apex up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.processing import resample_uniform
from swarmpaint.trajectory.shapes import distances_to_polyline

FloatArray = npt.NDArray[np.float64]

RESAMPLE_M = 0.01
"""Arc-length step at which a scored path is resampled [m] (1 cm)."""
PATTERN_CENTER_M = (0.0, 0.0, 1.0)
"""Centre of the built-in tracing patterns [m; world frame]."""


def pattern_polyline(
    name: str, size_m: float = 1.0, center_m: npt.ArrayLike = PATTERN_CENTER_M
) -> FloatArray:
    """A built-in pattern as a closed polyline ``(m, 3)`` (first vertex repeated), clockwise
    from the top as seen by the operator."""
    h = size_m / 2.0
    if name == "square":
        xz = np.array([[-h, h], [h, h], [h, -h], [-h, -h], [-h, h]])
    elif name == "triangle":
        xz = np.array([[0.0, h], [h, -h], [-h, -h], [0.0, h]])
    elif name == "circle":
        a = np.linspace(0.0, 2.0 * np.pi, 2001)
        xz = np.column_stack([h * np.sin(a), h * np.cos(a)])
    else:
        raise InputDataError(f"no built-in pattern {name!r}: use square, circle or triangle")
    out = np.zeros((len(xz), 3))
    out[:, 0], out[:, 2] = xz[:, 0], xz[:, 1]
    return out + np.asarray(center_m, dtype=np.float64)


def distance_stats(points_m: FloatArray, polyline_m: FloatArray) -> dict[str, float]:
    """Max, mean and RMS distance [m] of ``points_m (n, 3)`` to the polyline ``(m, 3)``."""
    d = distances_to_polyline(points_m, polyline_m)
    return {
        "max_m": float(d.max()),
        "mean_m": float(d.mean()),
        "rmse_m": float(np.sqrt(np.mean(d * d))),
    }


@dataclass(frozen=True)
class TracingScore:
    """The scores of one tracing trial [m, s]."""

    max_error_m: float
    mean_error_m: float
    rmse_m: float
    time_s: float


def tracing_score(path_m: npt.ArrayLike, ground_truth_m: FloatArray, time_s: float) -> TracingScore:
    """Score a path ``(n, 3)`` against the ground truth (module docstring)."""
    p = np.asarray(path_m, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.all(np.isfinite(p)):
        raise InputDataError(f"a scored path needs finite (n, 3) points, got shape {p.shape}")
    samples = resample_uniform(p, RESAMPLE_M) if len(p) > 1 else p
    stats = distance_stats(samples, ground_truth_m)
    return TracingScore(stats["max_m"], stats["mean_m"], stats["rmse_m"], float(time_s))


@dataclass(frozen=True)
class TargetingScore:
    """The scores of one targeting trial."""

    drone_errors_m: tuple[float, ...]
    """Horizontal error of each drone to its assigned target [m], by drone index."""
    mean_error_m: float
    max_error_m: float
    centroid_error_m: float
    time_s: float
    assignment: tuple[int, ...]
    """Target index of each drone."""


def targeting_score(
    final_m: npt.ArrayLike, targets_m: npt.ArrayLike, time_s: float
) -> TargetingScore:
    """Score final drone positions ``(n, 3)`` against targets ``(n, 3)`` (module docstring)."""
    f = np.asarray(final_m, dtype=np.float64)
    t = np.asarray(targets_m, dtype=np.float64)
    if f.ndim != 2 or f.shape != t.shape or f.shape[1] != 3 or len(f) == 0:
        raise InputDataError(
            f"targeting needs one target per drone, (n, 3) each; got {f.shape} and {t.shape}"
        )
    cost = np.linalg.norm(f[:, None, :2] - t[None, :, :2], axis=2)
    drones, targets = linear_sum_assignment(cost)
    errors = cost[drones, targets]
    centroid = float(np.linalg.norm(f[:, :2].mean(axis=0) - t[:, :2].mean(axis=0)))
    return TargetingScore(
        tuple(float(e) for e in errors),
        float(errors.mean()),
        float(errors.max()),
        centroid,
        float(time_s),
        tuple(int(k) for k in targets),
    )
