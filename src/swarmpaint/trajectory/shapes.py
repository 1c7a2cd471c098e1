"""Shape assist: recognise what a drawn stroke meant and fit the ideal shape to it.

A hand in the air drifts slowly off the line it means to follow, and no low-pass filter removes a
slow drift; drawing tools solve this by recognising the intended shape and replacing the stroke
with it. :func:`fit_stroke` takes one stroke ``(n, 2)`` in any units (screen pixels with y down,
or metres) and returns a :class:`ShapeFit`: a line, a polyline or polygon with its corners, a
circle, an ellipse, an arc, or the free curve itself when no model fits. Every threshold is
relative to the stroke's own size, so the answer does not depend on its units.

The method, step by step (the Trajectory page of the documentation has the measurements):

1. the stroke is smoothed lightly (:data:`SMOOTH_FRACTION` of its samples) and resampled at
   :data:`SAMPLES` equal steps of the arc length of a more smoothed copy, so that jitter where the
   pen is slow (at corners) does not lengthen it there; it is *closed* when the gap from its end
   to its start is at most :data:`CLOSED_GAP` of its length;
2. candidate models are fitted by least squares to the stroke's own samples (one per frame or
   pointer event, so each is an equal share of the drawing time, over which a drift averages out
   best): a total-least-squares line; a circle (Kasa's algebraic fit refined by a geometric fit,
   :func:`scipy.optimize.least_squares`), a circle when closed and an arc when open; an ellipse
   (Fitzgibbon's direct least-squares conic in Halir & Flusser's stable form, refined
   geometrically); a polygon or polyline whose corners are the peaks of the turning angle over
   chords of :data:`CORNER_SPAN` of the length, pruned while a corner saves less than
   :data:`PRUNE_RISE` of the error, with one total-least-squares line per side and each corner
   where two neighbouring sides meet, and no corner farther than :data:`CORNER_GAP` of its
   shorter side from the stroke;
3. each candidate's error is the larger of the RMS distances stroke to outline and outline to
   stroke, over the stroke's size (its bounding-box diagonal); the candidate with the smallest
   error times its complexity weight (:data:`WEIGHTS`) wins if that error is under its limit
   (:data:`LIMITS`, :data:`POLYLINE_LIMIT`), else the stroke is :attr:`ShapeKind.FREE`;
4. the winning model is fitted again with the snapping asked for: corners within
   ``snap_angle_deg`` of 90 degrees become right angles (the sides they join share one
   orientation, the length-weighted circular mean of their directions modulo 90 degrees, each
   side keeping its own least-squares offset), an orientation that close to level or upright
   becomes so, a near-square rectangle (:data:`EQUAL_SIDES`) a square, sizes snap to the
   ``grid`` and then the shape's bounding box onto its lines (:func:`grid_shift`); recognition
   sees the shape as drawn, so snapping never makes a shape free;
5. the outline is sampled densely, in the stroke's direction of travel, from its point nearest
   the stroke's start.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import least_squares
from scipy.signal import find_peaks

from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.filters import arc_length

FloatArray = npt.NDArray[np.float64]

SAMPLES = 256
"""Equal arc-length samples of the stroke that the models are fitted to."""
SMOOTH_FRACTION = 0.01
"""Gaussian width, as a fraction of the stroke's samples, of the smoothing before the fit."""
LENGTH_SMOOTH_FRACTION = 0.03
"""The same for the copy whose arc length spaces the samples (:func:`_resampled`)."""
MIN_TIMED_SAMPLES = 32
"""Fewest samples of a stroke that the models are fitted to directly (:func:`_timed_samples`)."""
CLOSED_GAP = 0.15
"""A stroke is closed when its end is at most this fraction of its length from its start."""
CORNER_SPAN = 0.06
"""Chord length, as a fraction of the stroke's length, over which the turning angle is measured."""
CORNER_MIN_DEG = 45.0
"""Smallest turn over two chords that counts as a corner."""
MIN_SIDE_DEG = 20.0
"""Neighbouring sides closer than this in direction are one side (the corner between them goes)."""
MAX_CORNERS = 8
"""A stroke with more corners than this is not a polygon."""
MIN_ARC_DEG = 30.0
"""An open circle fit sweeping less than this is a line, not an arc."""
ROUND_RATIO = 0.8
"""An ellipse whose minor / major axis ratio is above this is a circle."""
PRUNE_RISE = 1.15
"""A corner stays when removing it would raise the polygon's RMS error by more than this factor."""
EQUAL_SIDES = 0.1
"""Rectangle sides within this fraction of each other are made equal (a square)."""
CORNER_GAP = 0.12
"""A fitted corner farther than this fraction of its shorter side from the stroke was not drawn."""
GRID_TOLERANCE = 0.15
"""Sizes within this fraction of the grid step of a multiple of it snap to that multiple."""
GRID_PLACE_TOLERANCE = 0.10
"""A shape's bounding-box edge within this fraction of the grid step of a grid line moves onto it.
Tighter than :data:`GRID_TOLERANCE`: a hand's drift moves a whole shape more than it changes its
size. On ``swarmpaint bench tracing``, 15 % moved hand-drawn shapes meant 12.5 cm off the lines
onto them (mean error 0.3-0.9 cm worse than with no grid); 10 % costs them 0.2-0.5 cm and still
lands the shapes drawn on the grid."""
DENSE_STEPS = 720
"""The returned outline has points at most the stroke's size over this apart."""
CURVE_STEPS = 256
"""Segments of a fitted circle or ellipse (an arc: its share of them) while fitting."""


class ShapeKind(StrEnum):
    """What a stroke was recognised as."""

    LINE = "line"
    POLYGON = "polygon"
    CIRCLE = "circle"
    ELLIPSE = "ellipse"
    ARC = "arc"
    FREE = "free"


LIMITS: dict[ShapeKind, float] = {
    ShapeKind.LINE: 0.04,
    ShapeKind.POLYGON: 0.035,
    ShapeKind.CIRCLE: 0.04,
    ShapeKind.ELLIPSE: 0.035,
    ShapeKind.ARC: 0.03,
}
"""Largest relative RMS error (RMS distance / stroke size) at which a model is accepted. Measured
on ``swarmpaint bench tracing``'s hand, fast-hand and mouse strokes: the right model of a drawn
square, circle or triangle stays under these, the models of a free curve mostly do not."""
POLYLINE_LIMIT = 0.02
"""The same for an open polyline: a smooth free curve is often close to a few straight pieces, and
a free curve taken for a polyline is a worse mistake than a polyline left as drawn."""

WEIGHTS: dict[ShapeKind, float] = {
    ShapeKind.LINE: 1.0,
    ShapeKind.POLYGON: 1.0,
    ShapeKind.CIRCLE: 1.0,
    ShapeKind.ELLIPSE: 1.3,
    ShapeKind.ARC: 1.1,
}
"""Complexity weights: a model with more parameters must fit this much better to win."""


@dataclass(frozen=True)
class ShapeFit:
    """The recognised shape of one stroke, in the stroke's units."""

    kind: ShapeKind
    points: FloatArray
    """The ideal shape ``(m, 2)``, densely sampled, in the stroke's direction of travel, from the
    point nearest the stroke's start; a closed shape ends where it starts. FREE: the stroke."""
    corners: FloatArray
    """Corners ``(k, 2)`` of a polygon or polyline in the order of travel; ``(0, 2)`` otherwise."""
    closed: bool
    rms_error: float
    """RMS distance of the stroke's points to :attr:`points` (stroke units)."""


@dataclass(frozen=True)
class _Candidate:
    kind: ShapeKind
    outline: FloatArray
    corners: FloatArray
    closed: bool
    rel_error: float
    fitter: _Fitter


def fit_stroke(
    points: npt.ArrayLike, *, snap_angle_deg: float = 10.0, grid: float = 0.0
) -> ShapeFit:
    """Classify one stroke ``(n, 2)`` and fit its ideal shape (module docstring).

    ``grid`` > 0 snaps sizes (side lengths, radius, a polygon's width and height) to multiples
    of ``grid`` when within :data:`GRID_TOLERANCE` of a step of a multiple, then moves the shape
    so that its bounding box's edges lie on the grid's lines when within
    :data:`GRID_PLACE_TOLERANCE` of a step; corners within ``snap_angle_deg`` of 90 degrees
    snap to right angles. Raises :class:`InputDataError` for fewer than 2 points or non-finite
    points.
    """
    stroke = _validated(points)
    _check_options(snap_angle_deg, grid)
    u = _resampled(stroke)
    size = float(np.linalg.norm(np.ptp(u, axis=0))) if len(u) > 1 else 0.0
    if size <= 0.0:
        return _free(stroke, closed=False)
    closed = _is_closed(u)
    samples, at = _timed_samples(stroke, u)
    drawn = _Context(size, closed, 0.0, 0.0, samples, at)
    best = _choose(_candidates(u, drawn))
    if best is None:
        return _free(stroke, closed)
    ctx = dataclasses.replace(drawn, snap_rad=float(np.deg2rad(snap_angle_deg)), grid=float(grid))
    outline, corners = _snapped(best, u, ctx)
    points_out = _oriented(_densify(outline, ctx.step), best.closed, stroke)
    return ShapeFit(
        kind=best.kind,
        points=points_out,
        corners=_in_travel_order(corners, points_out),
        closed=best.closed,
        rms_error=float(np.sqrt(np.mean(distances_to_polyline(stroke, outline) ** 2))),
    )


def _snapped(best: _Candidate, u: FloatArray, ctx: _Context) -> tuple[FloatArray, FloatArray]:
    """The recognised model fitted again with the snapping asked for (outline, corners).

    Recognition sees the shape as drawn: snapping is what the operator asked to be done to the
    shape, and must not make a recognised shape free. Should the snapped fit not hold (a snapped
    corner now off the stroke), the drawn fit stands."""
    if ctx.snap_rad <= 0.0 and ctx.grid <= 0.0:
        return best.outline, best.corners
    fitted = _attempt(best.fitter, u, ctx)
    if fitted is None or fitted[0] is not best.kind:
        return best.outline, best.corners
    shift = grid_shift(fitted[1], ctx.grid)
    return fitted[1] + shift, fitted[2] + shift


def grid_shift(outline: FloatArray, grid: float) -> FloatArray:
    """The move ``(2,)`` that puts the edges of ``outline``'s bounding box on grid lines.

    On each axis the edge nearer a line of the ``grid`` moves onto it when within
    :data:`GRID_PLACE_TOLERANCE` of a step: a shape whose size is on the grid then has both
    edges on it (a 1 m square drawn 3 cm off lands on the lines). Zero where no edge is that
    close, and with no grid."""
    shift = np.zeros(2)
    if grid <= 0.0:
        return shift
    for k in range(2):
        edges = np.array([outline[:, k].min(), outline[:, k].max()])
        moves = np.round(edges / grid) * grid - edges
        nearest = float(moves[np.argmin(np.abs(moves))])
        if abs(nearest) <= GRID_PLACE_TOLERANCE * grid:
            shift[k] = nearest
    return shift


def _attempt(
    fitter: _Fitter, u: FloatArray, ctx: _Context
) -> tuple[ShapeKind, FloatArray, FloatArray] | None:
    """``fitter``'s model of ``u``, or None where the model does not apply: the fitter says so
    (:class:`_NoFitError`), its linear algebra breaks down on a degenerate stroke (all samples on
    one line: a singular system; a least-squares start that is not finite), or the outline it
    gives is not finite. The one place where a model's failure means "not this model"."""
    try:
        with np.errstate(invalid="ignore", divide="ignore"):  # a degenerate stroke's NaN: no fit
            kind, outline, corners = fitter(u, ctx)
    except (_NoFitError, np.linalg.LinAlgError, ValueError):
        return None
    if not (np.all(np.isfinite(outline)) and np.all(np.isfinite(corners))):
        return None
    return kind, outline, corners


def _validated(points: npt.ArrayLike) -> FloatArray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputDataError(f"a stroke must be an (n, 2) array of numbers: {exc}") from exc
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputDataError(f"a stroke must be an (n, 2) array of points, got shape {p.shape}")
    if len(p) < 2:
        raise InputDataError(f"a stroke needs at least 2 points to fit a shape, got {len(p)}")
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if bad.size:
        raise InputDataError(f"stroke point {int(bad[0])} is not finite: {p[bad[0]].tolist()}")
    return p


def _check_options(snap_angle_deg: float, grid: float) -> None:
    if not 0.0 <= snap_angle_deg <= 45.0:
        raise InputDataError(
            f"snap_angle_deg = {snap_angle_deg}: snap corners within 0 to 45 degrees of a right angle"
        )
    if not 0.0 <= grid < np.inf:
        raise InputDataError(f"grid = {grid}: give a grid step >= 0 (0: no size snapping)")


def _free(stroke: FloatArray, closed: bool) -> ShapeFit:
    return ShapeFit(ShapeKind.FREE, stroke.copy(), np.zeros((0, 2)), closed, 0.0)


def _smoothed(stroke: FloatArray, fraction: float) -> FloatArray:
    """The stroke smoothed by a Gaussian over ``fraction`` of its samples.

    Each end is extended by point reflection about it (``2 a - p``), so a straight end stays where
    it is drawn instead of being pulled inwards.
    """
    sigma = fraction * len(stroke)
    k = min(len(stroke) - 1, int(np.ceil(3.0 * sigma)))
    if sigma < 0.5 or k < 1:
        return stroke
    head = 2.0 * stroke[0] - stroke[k:0:-1]
    tail = 2.0 * stroke[-1] - stroke[-2 : -k - 2 : -1]
    padded = np.concatenate([head, stroke, tail])
    return np.asarray(gaussian_filter1d(padded, sigma, axis=0)[k:-k], dtype=np.float64)


def _timed_samples(stroke: FloatArray, u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The lightly smoothed samples and their places along ``u`` (:func:`_resampled`).

    A stroke of fewer than :data:`MIN_TIMED_SAMPLES` samples (a mouse line of two clicks) says
    nothing about time: its equal arc-length samples ``u`` stand in for it."""
    s = arc_length(_smoothed(stroke, LENGTH_SMOOTH_FRACTION))
    if len(stroke) < MIN_TIMED_SAMPLES or s[-1] <= 0.0:
        return u, np.arange(len(u), dtype=np.float64)
    return _smoothed(stroke, SMOOTH_FRACTION), s / s[-1] * (len(u) - 1)


def _resampled(stroke: FloatArray, n: int = SAMPLES) -> FloatArray:
    """``n`` samples of the lightly smoothed stroke at equal steps of the arc length of a more
    smoothed copy: jitter where the pen moves slowly (at corners) does not lengthen the stroke
    there, so the samples are equally spaced along the shape that was meant."""
    return _uniform(
        _smoothed(stroke, SMOOTH_FRACTION),
        n,
        arc_length(_smoothed(stroke, LENGTH_SMOOTH_FRACTION)),
    )


def _uniform(points: FloatArray, n: int, lengths: FloatArray | None = None) -> FloatArray:
    """``n`` points at equal steps of ``lengths`` (default: the arc length of ``points``)."""
    s = arc_length(points) if lengths is None else lengths
    keep = np.concatenate([[True], np.diff(s) > 0])
    p, s = points[keep], s[keep]
    if len(p) < 2:
        return np.asarray(p, dtype=np.float64)
    targets = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(targets, s, p[:, k]) for k in range(2)]).astype(np.float64)


def _is_closed(u: FloatArray) -> bool:
    length = arc_length(u)[-1]
    return bool(np.linalg.norm(u[-1] - u[0]) <= CLOSED_GAP * length)


def distances_to_polyline(points: FloatArray, polyline: FloatArray) -> FloatArray:
    """Distance ``(n,)`` from each point ``(n, k)`` to the nearest point of a polyline ``(m, k)``.

    Exact (per segment, not to the vertices); a polyline of one point gives the distance to it.
    """
    if len(polyline) == 1:
        return np.asarray(np.linalg.norm(points - polyline[0], axis=1), dtype=np.float64)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    ab2 = np.maximum(np.einsum("sk,sk->s", ab, ab), np.finfo(np.float64).tiny)
    out = np.empty(len(points))
    for lo in range(0, len(points), 128):
        p = points[lo : lo + 128, None, :]
        u = np.clip(np.einsum("nsk,sk->ns", p - a[None], ab) / ab2, 0.0, 1.0)
        gap = p - (a[None] + u[..., None] * ab[None])
        out[lo : lo + 128] = np.sqrt(np.min(np.einsum("nsk,nsk->ns", gap, gap), axis=1))
    return out


def _relative_error(u: FloatArray, outline: FloatArray, size: float) -> float:
    """The larger of the RMS distances stroke -> outline and outline -> stroke, over ``size``.

    Both ways, so that an outline which runs where nothing was drawn (a corner shooting past the
    stroke, an arc too long) costs as much as a stroke the outline misses."""
    there = np.sqrt(np.mean(distances_to_polyline(u, outline) ** 2))
    back = np.sqrt(np.mean(distances_to_polyline(_uniform(outline, len(u)), u) ** 2))
    return float(max(there, back) / size)


@dataclass(frozen=True)
class _Context:
    """What every model fit of one stroke needs besides its samples."""

    size: float
    """Bounding-box diagonal of the stroke (its units)."""
    closed: bool
    snap_rad: float
    grid: float
    samples: FloatArray
    """The stroke's own samples, lightly smoothed: one per frame or pointer event, so each is an
    equal share of the drawing time, and a drift (slow in time) is averaged best over them."""
    at: FloatArray
    """Where each of :attr:`samples` lies along the stroke, as a fractional index of ``u``."""

    @property
    def step(self) -> float:
        """Spacing of the densely sampled outlines."""
        return self.size / DENSE_STEPS


_Fitter = Callable[[FloatArray, _Context], tuple[ShapeKind, FloatArray, FloatArray]]


def _candidates(u: FloatArray, ctx: _Context) -> list[_Candidate]:
    fitters: list[_Fitter]
    if ctx.closed:
        fitters = [_fit_circle_closed, _fit_ellipse, _fit_polygon]
    else:
        fitters = [_fit_line, _fit_arc, _fit_polygon]
    out = []
    for fitter in fitters:
        fitted = _attempt(fitter, u, ctx)
        if fitted is None:
            continue
        kind, outline, corners = fitted
        error = _relative_error(u, outline, ctx.size)
        out.append(_Candidate(kind, outline, corners, ctx.closed, error, fitter))
    return out


def _choose(candidates: list[_Candidate]) -> _Candidate | None:
    accepted = [c for c in candidates if c.rel_error <= _limit(c)]
    if not accepted:
        return None
    return min(accepted, key=lambda c: c.rel_error * WEIGHTS[c.kind])


def _limit(candidate: _Candidate) -> float:
    if candidate.kind is ShapeKind.POLYGON and not candidate.closed:
        return POLYLINE_LIMIT
    return LIMITS[candidate.kind]


class _NoFitError(Exception):
    """This model does not apply to the stroke (too few corners, a degenerate fit)."""


def snap_to_grid(value: float, grid: float) -> float:
    """``value`` moved to the nearest positive multiple of ``grid`` if within the tolerance."""
    if grid <= 0.0:
        return value
    k = round(value / grid)
    if k >= 1 and abs(value - k * grid) <= GRID_TOLERANCE * grid:
        return float(k * grid)
    return value


def _densify(vertices: FloatArray, step: float) -> FloatArray:
    """The polyline through ``vertices`` with points at most ``step`` apart, vertices kept."""
    pieces = []
    for a, b in itertools.pairwise(vertices):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        pieces.append(a + np.linspace(0.0, 1.0, k, endpoint=False)[:, None] * (b - a))
    pieces.append(vertices[-1:])
    return np.concatenate(pieces)


def _unit(angle: FloatArray | float) -> FloatArray:
    a = np.asarray(angle, dtype=np.float64)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def _fit_line(u: FloatArray, ctx: _Context) -> tuple[ShapeKind, FloatArray, FloatArray]:
    centre = u.mean(axis=0)
    direction = _unit(axis_snapped(_line_direction(u), ctx.snap_rad))
    t0, t1 = float((u[0] - centre) @ direction), float((u[-1] - centre) @ direction)
    half = 0.5 * snap_to_grid(abs(t1 - t0), ctx.grid) * (1.0 if t1 >= t0 else -1.0)
    mid = 0.5 * (t0 + t1)
    ends = centre + np.outer([mid - half, mid + half], direction)
    return ShapeKind.LINE, ends, np.zeros((0, 2))


def fit_circle(u: FloatArray) -> tuple[FloatArray, float]:
    """Centre ``(2,)`` and radius of the least-squares circle through ``u`` ``(n, 2)``.

    Kasa's algebraic fit (linear least squares of ``x^2 + y^2 = 2 a x + 2 b y + c``) as the start of
    a geometric fit (sum of squared distances to the circle, Levenberg-Marquardt).
    """
    scale = float(np.linalg.norm(np.ptp(u, axis=0)))
    m = u.mean(axis=0)
    q = (u - m) / scale
    design = np.column_stack([2.0 * q, np.ones(len(q))])
    sol = np.linalg.lstsq(design, np.einsum("nk,nk->n", q, q), rcond=None)[0]
    r0 = float(np.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 1e-12)))

    def residual(x: FloatArray) -> FloatArray:
        return np.asarray(np.linalg.norm(q - x[:2], axis=1) - x[2], dtype=np.float64)

    fit = least_squares(residual, np.array([sol[0], sol[1], r0]), method="lm")
    return m + scale * fit.x[:2], abs(float(fit.x[2])) * scale


def _fit_circle_closed(u: FloatArray, ctx: _Context) -> tuple[ShapeKind, FloatArray, FloatArray]:
    centre, radius = fit_circle(ctx.samples)
    if radius > 2.0 * ctx.size:
        raise _NoFitError
    radius = snap_to_grid(radius, ctx.grid)
    a = np.linspace(0.0, 2.0 * np.pi, CURVE_STEPS + 1)
    outline = centre + radius * _unit(a)
    outline[-1] = outline[0]
    return ShapeKind.CIRCLE, outline, np.zeros((0, 2))


def _fit_arc(u: FloatArray, ctx: _Context) -> tuple[ShapeKind, FloatArray, FloatArray]:
    centre, radius = fit_circle(ctx.samples)
    if radius > 2.0 * ctx.size:
        raise _NoFitError
    rel = u - centre
    angles = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    sweep = angles[-1] - angles[0]
    if abs(sweep) < np.deg2rad(MIN_ARC_DEG) or abs(sweep) > 2.0 * np.pi:
        raise _NoFitError
    radius = snap_to_grid(radius, ctx.grid)
    steps = max(8, int(np.ceil(abs(sweep) / (2.0 * np.pi) * CURVE_STEPS)))
    outline = centre + radius * _unit(np.linspace(angles[0], angles[-1], steps + 1))
    return ShapeKind.ARC, outline, np.zeros((0, 2))


def fit_ellipse(u: FloatArray) -> tuple[FloatArray, float, float, float]:
    """Centre ``(2,)``, semi-axes ``a >= b`` and angle of ``a`` [rad] of the ellipse through ``u``.

    Fitzgibbon, Pilu & Fisher's direct least-squares ellipse (1999) in the numerically stable form
    of Halir & Flusser (1998), on centred and scaled points, refined by a geometric fit of the
    normalised radial distance. Raises :class:`_NoFitError` when the conic is not an ellipse.
    """
    scale = float(np.linalg.norm(np.ptp(u, axis=0)))
    m = u.mean(axis=0)
    x, y = ((u - m) / scale).T
    d1 = np.column_stack([x * x, x * y, y * y])
    d2 = np.column_stack([x, y, np.ones_like(x)])
    s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
    t = -np.linalg.solve(s3, s2.T)
    mm = s1 + s2 @ t
    mm = np.array([mm[2] / 2.0, -mm[1], mm[0] / 2.0])
    vecs = np.linalg.eig(mm)[1]
    vecs = np.real(vecs)
    cond = 4.0 * vecs[0] * vecs[2] - vecs[1] ** 2
    if not np.any(cond > 0):
        raise _NoFitError
    a1 = vecs[:, int(np.argmax(cond))]
    start = _conic_to_ellipse(np.concatenate([a1, t @ a1]))
    q = (u - m) / scale

    def residual(p: FloatArray) -> FloatArray:
        c, s = np.cos(p[4]), np.sin(p[4])
        d = q - p[:2]
        e1, e2 = (d[:, 0] * c + d[:, 1] * s) / p[2], (-d[:, 0] * s + d[:, 1] * c) / p[3]
        return np.asarray((np.hypot(e1, e2) - 1.0) * np.sqrt(abs(p[2] * p[3])), dtype=np.float64)

    fit = least_squares(residual, start, method="lm").x
    a, b, angle = abs(float(fit[2])), abs(float(fit[3])), float(fit[4])
    if b > a:
        a, b, angle = b, a, angle + np.pi / 2.0
    return m + scale * fit[:2], a * scale, b * scale, angle


def _conic_to_ellipse(coef: FloatArray) -> FloatArray:
    """``[cx, cy, a, b, angle]`` of the ellipse ``A x^2 + B xy + C y^2 + D x + E y + F = 0``."""
    a, b, c, d, e, f = coef
    den = b * b - 4.0 * a * c
    if den >= 0:
        raise _NoFitError
    cx, cy = (2.0 * c * d - b * e) / den, (2.0 * a * e - b * d) / den
    num = 2.0 * (a * e * e + c * d * d - b * d * e + den * f)
    root = np.sqrt((a - c) ** 2 + b * b)
    axes2 = [num * (a + c + root) / den**2, num * (a + c - root) / den**2]
    if min(axes2) <= 0:
        raise _NoFitError
    angle = 0.5 * np.arctan2(-b, c - a)
    return np.array([cx, cy, np.sqrt(axes2[0]), np.sqrt(axes2[1]), angle])


def _fit_ellipse(u: FloatArray, ctx: _Context) -> tuple[ShapeKind, FloatArray, FloatArray]:
    centre, a, b, angle = fit_ellipse(ctx.samples)
    if b / a > ROUND_RATIO or a > 2.0 * ctx.size:
        raise _NoFitError
    a, b = snap_to_grid(a, ctx.grid), snap_to_grid(b, ctx.grid)
    t = np.linspace(0.0, 2.0 * np.pi, CURVE_STEPS + 1)
    axes = _unit(angle)
    normal = np.array([-axes[1], axes[0]])
    outline = centre + np.outer(a * np.cos(t), axes) + np.outer(b * np.sin(t), normal)
    outline[-1] = outline[0]
    return ShapeKind.ELLIPSE, outline, np.zeros((0, 2))


def turning_angles(u: FloatArray, span: int, closed: bool) -> FloatArray:
    """Turn [rad] at each sample between the chords to ``span`` samples before and after it.

    Open strokes have no turn within ``span`` of their ends (0 there); closed ones wrap around.
    """
    if closed:
        loop = u[:-1]
        before = loop - np.roll(loop, span, axis=0)
        after = np.roll(loop, -span, axis=0) - loop
    else:
        before, after = u[span:-span] - u[: -2 * span], u[2 * span :] - u[span:-span]
    heading = np.arctan2(after[:, 1], after[:, 0]) - np.arctan2(before[:, 1], before[:, 0])
    turn = np.abs((heading + np.pi) % (2.0 * np.pi) - np.pi)
    return turn if closed else np.concatenate([np.zeros(span), turn, np.zeros(span)])


def find_corners(u: FloatArray, closed: bool) -> npt.NDArray[np.intp]:
    """Indices of the corners of ``u`` (equal arc-length samples): peaks of the turning angle."""
    span = max(2, round(CORNER_SPAN * (len(u) - 1)))
    smooth = gaussian_filter1d(u, span / 4.0, axis=0, mode="wrap" if closed else "nearest")
    turn = turning_angles(smooth, span, closed)
    if closed:
        # rotate so that the least turning sample comes first: no peak is split by the wrap
        shift = int(np.argmin(turn))
        peaks, _ = find_peaks(
            np.roll(turn, -shift), height=np.deg2rad(CORNER_MIN_DEG), distance=span
        )
        return np.sort((peaks + shift) % len(turn))
    peaks, _ = find_peaks(turn, height=np.deg2rad(CORNER_MIN_DEG), distance=span)
    return np.asarray(peaks, dtype=np.intp)


def _fit_polygon(u: FloatArray, ctx: _Context) -> tuple[ShapeKind, FloatArray, FloatArray]:
    vertices = _polygon_vertices(u, ctx)
    if _corner_gap(vertices, u, ctx.closed) > CORNER_GAP:
        raise _NoFitError  # a corner where nothing was drawn: a smooth bend, not a corner
    if ctx.closed:
        return ShapeKind.POLYGON, np.vstack([vertices, vertices[:1]]), vertices
    return ShapeKind.POLYGON, vertices, vertices[1:-1]


def _sides(ctx: _Context, corners: npt.NDArray[np.intp], n: int) -> list[FloatArray]:
    """The stroke's samples on each side, from corner to corner (both included: a drawn corner is
    rounded, and its samples still say where the two sides run); ``n`` samples in ``u``."""
    at = ctx.at
    if ctx.closed:
        bounds = list(zip(corners, np.roll(corners, -1), strict=True))
        return [
            ctx.samples[(at >= a) & (at <= b) if b > a else (at >= a) | (at <= b)]
            for a, b in bounds
        ]
    edges = [0, *(int(c) for c in corners), n - 1]
    return [ctx.samples[(at >= a) & (at <= b)] for a, b in itertools.pairwise(edges)]


def _line_direction(side: FloatArray) -> float:
    v = np.linalg.svd(side - side.mean(axis=0), full_matrices=False)[2][0]
    return float(np.arctan2(v[1], v[0]))


def _polygon_vertices(u: FloatArray, ctx: _Context) -> FloatArray:
    """Vertices of the polygon (closed: its corners) or polyline (open: ends and corners) of ``u``.

    Starts from the turning-angle corners (:func:`find_corners`) and drops, one at a time, the
    corner whose removal raises the RMS error least while that rise stays under
    :data:`PRUNE_RISE` (a wobble of the drift, not a corner). Raises :class:`_NoFitError` when
    ``u`` has too few or too many corners for a polygon.
    """
    closed = ctx.closed
    corners = find_corners(u, closed)
    vertices = _polygon_through(u, corners, ctx)
    error = _polyline_rms(u, vertices, closed)
    while len(corners) > (3 if closed else 1):
        trials = []
        for i in range(len(corners)):
            try:
                fewer = _polygon_through(u, np.delete(corners, i), ctx)
            except _NoFitError:
                continue
            trials.append((_polyline_rms(u, fewer, closed), i, fewer))
        if not trials or min(t[0] for t in trials) > PRUNE_RISE * error:
            break
        error, i, vertices = min(trials, key=lambda t: t[0])
        corners = np.delete(corners, i)
    return _regularised(vertices, closed, ctx.grid)


def _corner_gap(vertices: FloatArray, u: FloatArray, closed: bool) -> float:
    """Largest distance from a corner to the stroke, over the shorter of the corner's two sides.

    A drawn corner is cut by a few per cent of its sides; a polygon fitted to a smooth bend puts
    its corner well outside the bend, the more so the shorter its sides."""
    loop = np.vstack([vertices[-1:], vertices, vertices[:1]]) if closed else vertices
    corners, before, after = loop[1:-1], loop[:-2], loop[2:]
    sides = np.minimum(
        np.linalg.norm(corners - before, axis=1), np.linalg.norm(after - corners, axis=1)
    )
    gaps = distances_to_polyline(corners, u) / np.maximum(sides, np.finfo(np.float64).tiny)
    return float(gaps.max()) if len(gaps) else 0.0


def _polyline_rms(u: FloatArray, vertices: FloatArray, closed: bool) -> float:
    loop = np.vstack([vertices, vertices[:1]]) if closed else vertices
    return float(np.sqrt(np.mean(distances_to_polyline(u, loop) ** 2)))


def _polygon_through(u: FloatArray, corners: npt.NDArray[np.intp], ctx: _Context) -> FloatArray:
    """Vertices of the polygon with one least-squares side between each pair of corners."""
    closed = ctx.closed
    while True:
        if len(corners) < (3 if closed else 1) or len(corners) > MAX_CORNERS:
            raise _NoFitError
        sides = _sides(ctx, corners, len(u))
        if min(len(s) for s in sides) < 2:
            raise _NoFitError
        directions = np.array([_line_direction(s) for s in sides])
        weak = _parallel_neighbours(directions, closed)
        if weak is None:
            break
        corners = np.delete(corners, weak)
    directions = _snap_right_angles(directions, sides, closed, ctx.snap_rad)
    normals = _unit(directions + np.pi / 2.0)
    offsets = np.array([float(np.mean(s @ nrm)) for s, nrm in zip(sides, normals, strict=True)])
    vertices = _intersections(normals, offsets, closed)
    if not closed:
        ends = [_project(u[0], normals[0], offsets[0]), _project(u[-1], normals[-1], offsets[-1])]
        vertices = np.vstack([ends[0], vertices, ends[1]])
    return vertices


def _parallel_neighbours(directions: FloatArray, closed: bool) -> int | None:
    """Index of a corner whose two sides are within :data:`MIN_SIDE_DEG` of parallel, or None."""
    pairs = len(directions) if closed else len(directions) - 1
    for j in range(pairs):
        d = directions[(j + 1) % len(directions)] - directions[j]
        if abs((d + np.pi / 2.0) % np.pi - np.pi / 2.0) < np.deg2rad(MIN_SIDE_DEG):
            return (j + 1) % len(directions) if closed else j
    return None


def _snap_right_angles(
    directions: FloatArray, sides: list[FloatArray], closed: bool, snap_rad: float
) -> FloatArray:
    """Side directions [rad] with corners within ``snap_rad`` of 90 degrees made right angles,
    and sides within ``snap_rad`` of horizontal / vertical made so.

    Sides joined by such corners share one orientation modulo 90 degrees, the length-weighted
    circular mean of their directions; a side with no right angle at either end is a group of
    its own. A group's orientation within ``snap_rad`` of upright becomes upright
    (:func:`axis_snapped`): a rectangle drawn nearly upright becomes upright, a triangle's nearly
    level base level. (Turning the whole triangle with its base instead, measured on
    ``swarmpaint bench tracing``, is worse: the base's tilt is drift that the other sides do not
    share.)
    """
    groups = _right_angle_groups(directions, closed, snap_rad)
    weights = np.array([float(len(s)) for s in sides])  # time spent drawing each side
    out = directions.copy()
    for members in groups:
        z = np.sum(weights[members] * np.exp(4j * directions[members]))
        theta = axis_snapped(float(np.angle(z)) / 4.0, snap_rad)
        quarter = np.round((directions[members] - theta) / (np.pi / 2.0))
        out[members] = theta + quarter * np.pi / 2.0
    return out


def _right_angle_groups(
    directions: FloatArray, closed: bool, snap_rad: float
) -> list[npt.NDArray[np.intp]]:
    """Indices of the sides joined by corners within ``snap_rad`` of 90 degrees, group by group."""
    k = len(directions)
    parent = list(range(k))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for j in range(k if closed else k - 1):
        nxt = (j + 1) % k
        d = (directions[nxt] - directions[j]) % np.pi
        if abs(d - np.pi / 2.0) <= snap_rad:
            parent[root(nxt)] = root(j)
    roots = np.array([root(i) for i in range(k)])
    return [np.flatnonzero(roots == r) for r in dict.fromkeys(roots.tolist())]


def axis_snapped(angle: float, snap_rad: float) -> float:
    """``angle`` [rad], or the nearest multiple of 90 degrees when within ``snap_rad`` of it."""
    nearest = round(angle / (np.pi / 2.0)) * np.pi / 2.0
    return nearest if abs(angle - nearest) <= snap_rad else angle


def _intersections(normals: FloatArray, offsets: FloatArray, closed: bool) -> FloatArray:
    """Where each side line ``n . x = c`` meets the next (closed: the last meets the first)."""
    k = len(normals)
    pairs = range(k) if closed else range(k - 1)
    out = []
    for j in pairs:
        nxt = (j + 1) % k
        a = np.vstack([normals[j], normals[nxt]])
        if abs(np.linalg.det(a)) < 1e-9:
            raise _NoFitError  # neighbours made parallel (by snapping): they meet nowhere
        out.append(np.linalg.solve(a, np.array([offsets[j], offsets[nxt]])))
    pts = np.asarray(out, dtype=np.float64)
    return np.roll(pts, 1, axis=0) if closed else pts


def _project(p: FloatArray, normal: FloatArray, offset: float) -> FloatArray:
    return np.asarray(p - (p @ normal - offset) * normal, dtype=np.float64)


def _regularised(vertices: FloatArray, closed: bool, grid: float) -> FloatArray:
    """Sizes made regular: a rectangle with sides within :data:`EQUAL_SIDES` of each other
    becomes a square, and its sides snap to the grid; another polygon or polyline is stretched
    about its bounding box's centre so that the box's width and height, each when close, are
    multiples of the grid (the box a drawing tool's handles would snap)."""
    if closed and len(vertices) == 4 and _is_rectangle(vertices):
        return _rectangle_sized(vertices, grid)
    if grid <= 0.0:
        return vertices
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = hi - lo
    snapped = np.array([snap_to_grid(float(v), grid) if v > 0.0 else 0.0 for v in size])
    factor = np.divide(snapped, size, out=np.ones(2), where=size > 0.0)
    centre = 0.5 * (lo + hi)
    return np.asarray(centre + factor * (vertices - centre), dtype=np.float64)


def _is_rectangle(vertices: FloatArray) -> bool:
    sides = np.roll(vertices, -1, axis=0) - vertices
    unit = sides / np.linalg.norm(sides, axis=1, keepdims=True)
    return bool(np.all(np.abs(np.einsum("nk,nk->n", unit, np.roll(unit, -1, axis=0))) < 1e-9))


def _rectangle_sized(vertices: FloatArray, grid: float) -> FloatArray:
    """The rectangle ``vertices`` (4, 2), same centre, orientation and vertex order, with its
    sides made equal when within :data:`EQUAL_SIDES` of each other and then snapped to ``grid``."""
    centre = vertices.mean(axis=0)
    a, b = vertices[1] - vertices[0], vertices[2] - vertices[1]
    len_a, len_b = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if abs(len_a - len_b) <= EQUAL_SIDES * max(len_a, len_b):
        len_a = len_b = 0.5 * (len_a + len_b)
    ua = a / np.linalg.norm(a) * snap_to_grid(len_a, grid)
    ub = b / np.linalg.norm(b) * snap_to_grid(len_b, grid)
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    return np.asarray(centre + corners[:, :1] * ua + corners[:, 1:] * ub, dtype=np.float64)


def _signed_area(loop: FloatArray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _oriented(outline: FloatArray, closed: bool, stroke: FloatArray) -> FloatArray:
    """The outline in the stroke's direction of travel, from its point nearest the stroke's start."""
    if not closed:
        flip = np.linalg.norm(outline[0] - stroke[0]) > np.linalg.norm(outline[-1] - stroke[0])
        return outline[::-1].copy() if flip else outline
    loop = outline[:-1]
    if np.sign(_signed_area(loop)) != np.sign(_signed_area(stroke)):
        loop = loop[::-1]
    i = int(np.argmin(np.linalg.norm(loop - stroke[0], axis=1)))
    rolled = np.roll(loop, -i, axis=0)
    return np.vstack([rolled, rolled[:1]])


def _in_travel_order(corners: FloatArray, outline: FloatArray) -> FloatArray:
    if len(corners) == 0:
        return np.zeros((0, 2))
    at = np.argmin(np.linalg.norm(outline[:-1, None, :] - corners[None], axis=2), axis=0)
    return np.asarray(corners[np.argsort(at, kind="stable")], dtype=np.float64)
