"""Shape assist for the operator session: the ideal shape of a finished stroke, on the screen.

A stroke drawn in the air drifts slowly off what the operator meant, and no smoother removes a
slow drift; drawing tools recognise the shape meant instead. :func:`fit_shape` fits a finished
stroke with :func:`swarmpaint.trajectory.shapes.fit_stroke` and gives the shape back in screen
pixels, ready to take the stroke's place in the drawn path.

The fit is made in the plane the drones fly in (x right, z up, metres, through Eq. 1), not in
pixels: the screen's pixels are not square in metres (640 x 480 px over a 2 m x 2 m zone), so a
circle, a right angle or a grid step in pixels would not be one in flight. The fitted outline is
then mapped back to pixels, clipped to the screen and thinned to the vertices that matter
(:func:`simplify`, within :data:`SIMPLIFY_PX`): a square is its corners, a circle some fifty
points. A free curve has no shape; a fit that would change nothing one could see (within
:data:`UNCHANGED_PX` of the stroke everywhere, e.g. a ruler-straight mouse line) says so
(:attr:`FittedShape.changes_nothing`), and the session does not ask about it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.trajectory.processing import screen_to_world, world_to_screen
from swarmpaint.trajectory.shapes import ShapeFit, ShapeKind, distances_to_polyline, fit_stroke

FloatArray = npt.NDArray[np.float64]

SIMPLIFY_PX = 0.25
"""Largest distance [px] of the dense fitted outline from the thinned one that replaces it."""
UNCHANGED_PX = 2.0
"""A fit within this distance [px] of every sample of the stroke, and the stroke within this of
the fit, changes nothing visible: no suggestion."""
RIGHT_ANGLE_DEG = 1.0
"""Corners this close to 90 degrees make a four-cornered shape a rectangle (or a square)."""
EQUAL_SIDES = 0.05
"""Sides within this fraction of their mean length make a rectangle a square."""
MOVED_RADII = 3.0
"""A stroke must span this many ``session.pen_still_px`` before resting the pen ends it."""
_POLYGON_NAMES = {3: "triangle", 5: "pentagon", 6: "hexagon"}


@dataclass(frozen=True)
class FittedShape:
    """The shape recognised in one stroke, in screen pixels."""

    kind: ShapeKind
    label: str
    """What the operator reads: ``line``, ``square``, ``rectangle``, ``triangle``, ``circle``, ..."""
    points_px: FloatArray
    """The ideal shape ``(m, 2)``, in the stroke's direction of travel, thinned to its vertices."""
    corners_px: FloatArray
    """Corners ``(k, 2)`` of a polygon or polyline; ``(0, 2)`` for other kinds."""
    closed: bool
    rms_error_m: float
    """RMS distance of the stroke to the shape in the flight plane [m]."""
    changes_nothing: bool = False
    """The shape and the stroke lie within :data:`UNCHANGED_PX` of each other: taking it would
    change nothing one could see, so it is not worth a question."""


@dataclass(frozen=True)
class ShapeSuggestion:
    """A fitted shape offered in place of one stroke of the drawn path, awaiting an answer."""

    shape: FittedShape
    stroke: int
    """Index of the stroke in :attr:`DrawnPath.strokes`."""
    revision: int
    """:attr:`DrawnPath.revision` it was made for: any later change to the path voids it."""
    source: str
    """``hand`` or ``mouse``: a mouse stroke is flown as soon as it is answered."""
    preview_m: FloatArray | None
    """The processed path ``(n, 3)`` the drawing would become with the shape taken, or None."""

    def as_dict(self) -> dict[str, Any]:
        """The snapshot's ``path.suggestion``."""
        s = self.shape
        return {
            "kind": str(s.kind),
            "label": s.label,
            "points_px": s.points_px,
            "corners_px": s.corners_px,
            "closed": s.closed,
            "rms_error_m": s.rms_error_m,
            "stroke": self.stroke,
            "source": self.source,
            "preview_m": [] if self.preview_m is None else self.preview_m,
        }


def fit_shape(points_px: npt.ArrayLike, cfg: Config) -> FittedShape | None:
    """The shape meant by one stroke ``(n, 2)`` [px], or None for a free curve."""
    stroke = np.asarray(points_px, dtype=np.float64)
    if len(stroke) < 2:
        return None
    fit = fit_stroke(
        _to_plane(stroke, cfg),
        snap_angle_deg=cfg.trajectory.snap_right_angle_deg,
        grid=cfg.trajectory.snap_grid_m,
    )
    if fit.kind == ShapeKind.FREE:
        return None
    dense_px = on_screen(_to_screen(fit.points, cfg), cfg)
    shape_px = simplify(dense_px, SIMPLIFY_PX)
    return FittedShape(
        kind=fit.kind,
        label=shape_label(fit),
        points_px=shape_px,
        corners_px=on_screen(_to_screen(fit.corners, cfg), cfg),
        closed=fit.closed,
        rms_error_m=fit.rms_error,
        changes_nothing=_unchanged(stroke, shape_px, dense_px),
    )


def shape_label(fit: ShapeFit) -> str:
    """A name for the operator: the kind, or for polygons what they look like."""
    if fit.kind != ShapeKind.POLYGON:
        return str(fit.kind)
    k = len(fit.corners)
    if not fit.closed:
        return f"polyline ({k} corner{'s' * (k != 1)})"
    if k == 4:
        return _quadrilateral(fit.corners)
    return _POLYGON_NAMES.get(k, f"{k}-sided polygon")


def _quadrilateral(corners: FloatArray) -> str:
    sides = np.roll(corners, -1, axis=0) - corners
    lengths = np.linalg.norm(sides, axis=1)
    turn = np.einsum("ij,ij->i", sides, np.roll(sides, -1, axis=0))
    cos = turn / np.maximum(lengths * np.roll(lengths, -1), 1e-12)
    if np.max(np.abs(cos)) > np.sin(np.deg2rad(RIGHT_ANGLE_DEG)):
        return "quadrilateral"
    equal = np.ptp(lengths) <= EQUAL_SIDES * float(np.mean(lengths))
    return "square" if equal else "rectangle"


def simplify(points: FloatArray, tolerance: float) -> FloatArray:
    """Ramer-Douglas-Peucker: the fewest of ``points`` ``(n, 2)`` whose polyline stays within
    ``tolerance`` of every point; the first and last are always kept."""
    if len(points) < 3:
        return points.copy()
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    spans = [(0, len(points) - 1)]
    while spans:
        a, b = spans.pop()
        if b - a < 2:
            continue
        inner = points[a + 1 : b]
        d = distances_to_polyline(inner, points[[a, b]])
        worst = int(np.argmax(d))
        if d[worst] > tolerance:
            k = a + 1 + worst
            keep[k] = True
            spans += [(a, k), (k, b)]
    kept: FloatArray = points[keep]
    return kept


def _unchanged(stroke_px: FloatArray, shape_px: FloatArray, dense_px: FloatArray) -> bool:
    """True when the stroke and the shape lie within :data:`UNCHANGED_PX` of each other.

    The stroke is measured against the thinned shape (within :data:`SIMPLIFY_PX` of the dense
    one, and a few vertices: fast), and only a stroke that is near gets the dense shape measured
    against it.
    """
    near = float(np.max(distances_to_polyline(stroke_px, shape_px))) <= UNCHANGED_PX
    return near and float(np.max(distances_to_polyline(dense_px, stroke_px))) <= UNCHANGED_PX


def _to_plane(points_px: FloatArray, cfg: Config) -> FloatArray:
    """Screen pixels ``(n, 2)`` to the flight plane ``(n, 2)``: x and z [m] by Eq. 1."""
    world = screen_to_world(points_px, None, cfg.screen, cfg.zone)
    plane: FloatArray = world[:, [0, 2]]
    return plane


def _to_screen(plane_m: FloatArray, cfg: Config) -> FloatArray:
    """The flight plane ``(n, 2)`` [m] back to screen pixels ``(n, 2)``."""
    p = np.asarray(plane_m, dtype=np.float64).reshape(-1, 2)
    world = np.column_stack([p[:, 0], np.zeros(len(p)), p[:, 1]])
    return world_to_screen(world, cfg.screen, cfg.zone)[0]


def on_screen(points_px: FloatArray, cfg: Config) -> FloatArray:
    """Points ``(..., 2)`` [px] clipped onto the ``screen.width_px`` x ``screen.height_px`` screen."""
    size = np.array([cfg.screen.width_px, cfg.screen.height_px], dtype=np.float64)
    clipped: FloatArray = np.clip(points_px, 0.0, size)
    return clipped


class StillPen:
    """Tells when the pen has come to rest: within ``radius_px`` of one spot for ``hold_s``.

    Only once the stroke has moved (its extent is past :data:`MOVED_RADII` radii), so a pause
    right after the pen goes down does not end an empty stroke. Once at rest the pen is
    :meth:`resting` until it leaves that spot: then the next stroke begins.
    """

    def __init__(self, radius_px: float, hold_s: float) -> None:
        self.radius_px = radius_px
        self.hold_s = hold_s
        self._anchor: FloatArray | None = None
        self._since_s = 0.0
        self._lo = np.full(2, np.inf)
        self._hi = np.full(2, -np.inf)
        self._rest: FloatArray | None = None

    def start(self) -> None:
        """A new stroke begins."""
        self._anchor, self._rest = None, None
        self._lo, self._hi = np.full(2, np.inf), np.full(2, -np.inf)

    def rested(self, tip_px: FloatArray, t_s: float) -> bool:
        """Add the pen position at ``t_s``; True when the pen has just come to rest."""
        tip = np.asarray(tip_px, dtype=np.float64)
        self._lo, self._hi = np.minimum(self._lo, tip), np.maximum(self._hi, tip)
        if self._anchor is None or self._away(tip, self._anchor):
            self._anchor, self._since_s = tip.copy(), t_s
            return False
        moved = float(np.hypot(*(self._hi - self._lo))) > MOVED_RADII * self.radius_px
        if not moved or t_s - self._since_s + 1e-9 < self.hold_s:
            return False
        self.start()
        self._rest = tip.copy()
        return True

    def resting(self, tip_px: FloatArray) -> bool:
        """True while the pen stays where it came to rest (nothing to draw there)."""
        if self._rest is None:
            return False
        if self._away(np.asarray(tip_px, dtype=np.float64), self._rest):
            self._rest = None
            return False
        return True

    def _away(self, tip: FloatArray, spot: FloatArray) -> bool:
        return float(np.hypot(*(tip - spot))) > self.radius_px
