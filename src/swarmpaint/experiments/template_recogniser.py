"""A $1-style template recogniser, the baseline the shape assist's fitter is measured against.

Wobbrock, Wilson & Li, "Gestures without libraries, toolkits or training: a $1 recognizer for user
interface prototypes" (UIST 2007): a stroke is resampled to :data:`POINTS` points at equal arc
length, turned so that the line from its centroid to its first point lies along +x, scaled
(separately in x and y) to a unit box and centred; its distance to a template prepared the same way
is the mean distance between corresponding points at the best turn within +-45 degrees (golden
section search to 2 degrees), and its score ``1 - d / (sqrt(2) / 2)``. The best template names the
stroke if its score reaches :data:`ACCEPT_SCORE` (the paper's recognisers accept around 0.8-0.9),
else it is a free curve.

$1 compares point sequences, so a template stands for one start and one direction of travel: each
shape has :data:`START_POINTS` starts in both directions. It names a stroke but fits nothing; to fly
the shape it names, :func:`place_in_box` stretches the template's ideal shape to the stroke's
bounding box, the usual way to turn such a label into a shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.trajectory.processing import resample_uniform

Array = npt.NDArray[np.float64]

POINTS = 64
"""Points a stroke and a template are resampled to."""
START_POINTS = 8
"""Starts along each closed template (each in both directions of travel)."""
ACCEPT_SCORE = 0.85
"""Lowest score at which the best template names the stroke."""
_PHI = 0.5 * (np.sqrt(5.0) - 1.0)


@dataclass(frozen=True)
class Template:
    """One shape at one start and direction, prepared for matching."""

    name: str
    points: Array
    """Normalised points ``(POINTS, 2)``."""


def _resampled(points: Array) -> Array:
    p = np.asarray(points, dtype=np.float64)
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    dense = resample_uniform(p, length / (POINTS - 1)) if length > 0 else np.repeat(p[:1], 2, 0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], POINTS)
    return np.column_stack([np.interp(t, s, dense[:, k]) for k in range(2)])


def _turned(p: Array, angle: float) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.asarray(p @ np.array([[c, s], [-s, c]]), dtype=np.float64)


def normalised(points: Array) -> Array:
    """$1's steps 1-3: resample, turn the indicative angle to 0, scale to a unit box, centre."""
    p = _resampled(points)
    centre = p.mean(axis=0)
    first = p[0] - centre
    p = _turned(p - centre, -float(np.arctan2(first[1], first[0])))
    extent = np.maximum(np.ptp(p, axis=0), 1e-12)
    p = p / extent
    return np.asarray(p - p.mean(axis=0), dtype=np.float64)


def templates(shapes: dict[str, Array]) -> list[Template]:
    """Templates of closed shapes ``name -> (m, 2)`` (first point repeated at the end)."""
    out = []
    for name, loop in shapes.items():
        ring = _resampled(loop)[:-1]
        for k in range(START_POINTS):
            start = np.roll(ring, -k * len(ring) // START_POINTS, axis=0)
            for path in (start, start[::-1]):
                out.append(Template(name, normalised(np.vstack([path, path[:1]]))))
    return out


def _path_distance(a: Array, b: Array) -> float:
    return float(np.mean(np.linalg.norm(a - b, axis=1)))


def _best_angle_distance(p: Array, t: Array) -> float:
    lo, hi = -np.pi / 4.0, np.pi / 4.0
    x1, x2 = _PHI * lo + (1 - _PHI) * hi, (1 - _PHI) * lo + _PHI * hi
    f1, f2 = _path_distance(_turned(p, x1), t), _path_distance(_turned(p, x2), t)
    while hi - lo > np.deg2rad(2.0):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = _PHI * lo + (1 - _PHI) * hi
            f1 = _path_distance(_turned(p, x1), t)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = (1 - _PHI) * lo + _PHI * hi
            f2 = _path_distance(_turned(p, x2), t)
    return min(f1, f2)


def recognise(points: Array, known: list[Template]) -> tuple[str, float]:
    """The best template's name and score, or ``("free", score)`` below :data:`ACCEPT_SCORE`."""
    p = normalised(points)
    best = min(known, key=lambda t: _best_angle_distance(p, t.points))
    score = 1.0 - _best_angle_distance(p, best.points) / (0.5 * np.sqrt(2.0))
    return (best.name if score >= ACCEPT_SCORE else "free"), float(score)


def place_in_box(shape: Array, stroke: Array) -> Array:
    """The ideal ``shape`` ``(m, 2)`` stretched onto the bounding box of ``stroke`` ``(n, 2)``."""
    lo, hi = shape.min(axis=0), shape.max(axis=0)
    s_lo, s_hi = stroke.min(axis=0), stroke.max(axis=0)
    return np.asarray(s_lo + (shape - lo) / np.maximum(hi - lo, 1e-12) * (s_hi - s_lo))
