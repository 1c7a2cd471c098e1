"""Formations from a drawn contour: drones spread evenly along it, or filling its area (issue 12).

A :class:`Contour` is a polyline ``(k, 3)`` [m] (a figure drawn by hand or mouse, or a path of an
SVG file), open or closed. Two ways to put drones on it, both keeping every two slots at least
``spacing_m`` apart (the caller passes the safety distance plus its margin, or more):

* along the contour: ``n`` slots at equal arc-length steps (:func:`spread_along`); a closed
  contour has ``n`` equal gaps and starts at its first vertex (or, where those slots come too
  close, at the part of a step after it that keeps them farthest apart: :func:`best_turn`), an
  open one has its two ends as slots and ``n - 1`` equal gaps. Several contours share the drones in proportion to their
  lengths. A chord is never longer than its arc, so ``floor(L / spacing)`` slots (closed) is an
  upper bound, and so is the number of cubes with the spacing as diagonal that cover the
  figure's bounding box; corners and parts of the figure that come close to each other can
  bring slots nearer than the arc step, so :func:`how_many_fit` steps down from the smaller
  bound until the spread slots are far enough apart (one count at a time near the bound, then
  in doubling steps and by bisection);
* filling a closed contour's area: a hexagonal (or square) lattice of pitch ``spacing_m``,
  anchored at the contour's vertex mean, clipped to the polygon with
  :class:`matplotlib.path.Path` (:func:`fill_area`); several contours are filled by the even-odd
  rule, as SVG draws them. A contour in 3D is filled in its best-fit
  plane (the two main axes of its vertices).

:func:`contour_slots` gives the slots for ``n`` drones, or one line saying how many fit;
:func:`check_in_zone` refuses slots outside the goal box of the geofence. Separations use a
k-d tree (n log n).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from matplotlib.path import Path as PolygonPath

from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.safety import goal_bounds, min_separation_m

FloatArray = npt.NDArray[np.float64]
Lattice = Literal["hex", "square"]

MIN_LENGTH_M = 1e-6
"""Contours shorter than this [m] are degenerate."""
MAX_COORDINATE = 1e12
"""Largest coordinate a contour may have, in its drawing's unit: far beyond any drawing, and
small enough that lengths and areas cannot overflow."""
MAX_LATTICE_POINTS = 2_000_000
"""Most lattice points a fill may try: twenty for each of the most drones a swarm may have, and
a few hundred megabytes. A larger lattice is a figure far too large for its spacing."""
FILL_BISECTIONS = 24
"""Bisection steps for the widest lattice pitch that holds n drones."""
FLAT_RATIO = 1e-6
"""A closed contour whose points spread across its main direction by less than this share of
their spread along it lies on a line: it has no inside. (Not its signed area: the two lobes of a
figure eight cancel, yet it has two insides.)"""


@dataclass(frozen=True)
class Contour:
    """A polyline ``points_m`` ``(k, 3)`` [m]; ``closed`` joins its last point to its first."""

    points_m: FloatArray
    closed: bool

    @property
    def segments_m(self) -> FloatArray:
        """Segment vectors ``(k - 1, 3)`` (``(k, 3)`` when closed)."""
        pts = np.vstack([self.points_m, self.points_m[:1]]) if self.closed else self.points_m
        return np.diff(pts, axis=0)

    @property
    def length_m(self) -> float:
        """Arc length [m], the closing segment included when closed."""
        return float(np.linalg.norm(self.segments_m, axis=1).sum())


def make_contour(points: npt.ArrayLike, closed: bool, what: str = "contour") -> Contour:
    """A checked :class:`Contour` from ``(k, 2)`` (z = 0) or ``(k, 3)`` points [m].

    Repeated consecutive points are dropped (and a closed contour's last point when it repeats the
    first); InputDataError, one line, for non-finite points, fewer than 2 distinct points (3 when
    closed), or a length below MIN_LENGTH_M.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise InputDataError(f"{what}: points must be (k, 2) or (k, 3) metres, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputDataError(f"{what}: points must be finite numbers")
    if np.any(np.abs(pts) > MAX_COORDINATE):
        raise InputDataError(
            f"{what}: a coordinate is beyond ±{MAX_COORDINATE:g}; is the drawing damaged? "
            "(a figure is scaled to the flight zone, so any smaller unit will do)"
        )
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > MIN_LENGTH_M
    pts = pts[keep]
    if closed and len(pts) > 1 and np.linalg.norm(pts[-1] - pts[0]) <= MIN_LENGTH_M:
        pts = pts[:-1]
    least = 3 if closed else 2
    if len(pts) < least:
        kind = "a closed" if closed else "an open"
        raise InputDataError(
            f"{what} is degenerate: {kind} contour needs {least} distinct points, "
            f"got {len(pts)}; draw a larger figure"
        )
    contour = Contour(pts, closed)
    if contour.length_m < MIN_LENGTH_M:
        raise InputDataError(f"{what} is degenerate: it has no length; draw a larger figure")
    return contour


def spread_along(contours: Sequence[Contour], n: int, phase: float = 0.0) -> FloatArray:
    """``(n, 3)`` slots at equal arc-length steps along ``contours`` (module docstring).

    The drones are shared by length (largest remainders); a contour that gets one drone has it at
    its first vertex (closed) or its midpoint (open). A closed contour's slots start ``phase``
    steps after its first vertex.
    """
    if n < 1:
        raise InputDataError(f"a formation needs at least one drone, got n = {n}")
    if not contours:
        raise InputDataError("a contour formation needs at least one contour")
    counts = _share(np.array([c.length_m for c in contours]), n)
    return np.vstack(
        [_stations(c, int(m), phase) for c, m in zip(contours, counts, strict=True) if m]
    )


PHASES = 8
"""Turns (fractions of one arc step) :func:`best_turn` tries for the slots of closed contours."""


def best_turn(contours: Sequence[Contour], n: int) -> FloatArray:
    """:func:`spread_along` at the one of PHASES turns (the first vertex's on a tie) whose
    closest two slots are farthest apart. Where two parts of a figure meet in a cusp (a heart's
    notch), a slot at the cusp has a neighbour on each side almost on it; turned slots straddle
    it. Scaling the figure scales every distance, so the best turn is that of any size."""
    if not any(c.closed for c in contours):
        return spread_along(contours, n)  # nothing to turn
    turns = [spread_along(contours, n, k / PHASES) for k in range(PHASES)]
    return max(turns, key=min_separation_m)


def spaced_along(contours: Sequence[Contour], n: int, spacing_m: float) -> FloatArray | None:
    """:func:`spread_along`'s slots if they keep ``spacing_m``, else :func:`best_turn`'s if they
    do, else None: a figure keeps the layout from its first vertex wherever that holds."""
    slots = spread_along(contours, n)
    if keeps_spacing(slots, spacing_m):
        return slots
    if not any(c.closed for c in contours):
        return None
    turned = best_turn(contours, n)
    return turned if keeps_spacing(turned, spacing_m) else None


EXACT_CHECKS = 32
"""Counts below the upper bound that :func:`how_many_fit` tries one by one."""


def how_many_fit(
    contours: Sequence[Contour] | Contour,
    spacing_m: float,
    fill: bool = False,
    lattice: Lattice = "hex",
) -> int:
    """How many drones fit at ``spacing_m``: the lattice points inside (``fill``), or, along the
    contours, a count whose evenly spread slots are all ``spacing_m`` apart; 0 when none fits.
    :func:`contour_slots` with that count succeeds.

    Along the contours the count is the largest that fits when one of the :data:`EXACT_CHECKS`
    counts below the upper bound (module docstring) does, as for any figure that comes close to
    its bound. Past them (a scribble whose parts cross, or a long zigzag: each count costs a k-d
    tree, and hundreds of them took seconds) the count steps down in doubling steps to one that
    fits, then bisects towards the next one that did not: a count that fits, perhaps a little
    below the largest, for tens of checks instead of hundreds."""
    many = _as_list(contours)
    _check_spacing(spacing_m)
    if fill:
        return len(fill_area(many, spacing_m, lattice))

    def fits(n: int) -> bool:  # unturned: a turn costs PHASES layouts, and counts are many
        return keeps_spacing(spread_along(many, n), spacing_m)

    bound = min(sum(_arc_bound(c, spacing_m) for c in many), _packing_bound(many, spacing_m))
    for n in range(bound, max(bound - EXACT_CHECKS, 0), -1):
        if fits(n):
            return n
    failing, step = bound - EXACT_CHECKS + 1, 1
    while failing - step >= 1 and not fits(failing - step):
        failing, step = failing - step, 2 * step
    found = max(failing - step, 0)  # fits (one drone always does), or 0 below the first count
    while failing - found > 1:
        middle = (found + failing) // 2
        found, failing = (middle, failing) if fits(middle) else (found, middle)
    return found


def contour_slots(
    contours: Sequence[Contour] | Contour,
    n: int,
    spacing_m: float,
    fill: bool = False,
    lattice: Lattice = "hex",
) -> FloatArray:
    """Slots ``(n, 3)`` [m] for ``n`` drones on (or, ``fill``, inside) ``contours``, every two at
    least ``spacing_m`` apart; InputDataError saying how many fit when ``n`` do not.

    Filling uses the widest lattice pitch (found by bisection, at least ``spacing_m``) that still
    holds ``n`` points, and drops the surplus evenly in lattice order.
    """
    many = _as_list(contours)
    _check_spacing(spacing_m)
    if n < 1:
        raise InputDataError(f"a formation needs at least one drone, got n = {n}")
    slots = _fill_n(many, n, spacing_m, lattice) if fill else spaced_along(many, n, spacing_m)
    if slots is None:
        fit = how_many_fit(many, spacing_m, fill, lattice)
        where = "inside" if fill else "along"
        raise InputDataError(
            f"{n} drones do not fit {where} the figure at {spacing_m:.2f} m spacing ({fit} do): "
            "draw a larger figure, use fewer drones or a smaller spacing"
        )
    return slots


def fill_area(
    contours: Sequence[Contour] | Contour, spacing_m: float, lattice: Lattice = "hex"
) -> FloatArray:
    """Lattice points ``(m, 3)`` [m] of pitch ``spacing_m`` inside the closed ``contours``.

    Several contours are filled together by the even-odd rule, as SVG draws them (a circle
    inside a circle leaves a ring); they must then lie in one horizontal plane. InputDataError
    for an open contour, one with no area, or several that are not in one horizontal plane.
    """
    many = _as_list(contours)
    _check_spacing(spacing_m)
    if not all(c.closed for c in many):
        raise InputDataError("only a closed contour has an area to fill; close the figure")
    if len(many) == 1:
        origin, axes = _plane(many[0])
    else:
        heights = np.concatenate([c.points_m[:, 2] for c in many])
        if np.ptp(heights) > MIN_LENGTH_M:
            raise InputDataError("contours filled together must lie in one horizontal plane")
        origin, axes = np.array([0.0, 0.0, heights[0]]), np.eye(3)[:2]
    flats = [(c.points_m - origin) @ axes.T for c in many]
    for flat in flats:
        spread = np.linalg.svd(flat - flat.mean(axis=0), compute_uv=False)
        if spread[1] <= FLAT_RATIO * spread[0]:
            raise InputDataError(
                "the figure encloses no area (its points lie on a line): draw an outline"
            )
    everything = np.vstack(flats)
    grid = _lattice(everything.min(axis=0), everything.max(axis=0), spacing_m, lattice)
    crossings = sum(PolygonPath(f, closed=True).contains_points(grid).astype(int) for f in flats)
    inside = grid[np.asarray(crossings) % 2 == 1]
    points: FloatArray = origin + inside @ axes
    return points


def check_in_zone(slots_m: FloatArray, cfg: Config, what: str = "the formation") -> None:
    """InputDataError, one line, when a slot is outside the goal box of the geofence."""
    lo, hi = goal_bounds(cfg)
    low, high = slots_m.min(axis=0), slots_m.max(axis=0)
    if np.any(low < lo - 1e-9) or np.any(high > hi + 1e-9):
        raise InputDataError(
            f"{what} spans x {low[0]:.2f}..{high[0]:.2f}, y {low[1]:.2f}..{high[1]:.2f}, "
            f"z {low[2]:.2f}..{high[2]:.2f} m, outside the geofence's goal box x {lo[0]:.2f}.."
            f"{hi[0]:.2f}, y {lo[1]:.2f}..{hi[1]:.2f}, z {lo[2]:.2f}..{hi[2]:.2f} m: make it "
            "smaller or the zone larger"
        )


def _as_list(contours: Sequence[Contour] | Contour) -> list[Contour]:
    many = [contours] if isinstance(contours, Contour) else list(contours)
    if not many:
        raise InputDataError("a contour formation needs at least one contour")
    return many


def _check_spacing(spacing_m: float) -> None:
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise InputDataError(f"spacing must be a positive number of metres, got {spacing_m!r}")


def _share(lengths_m: FloatArray, n: int) -> npt.NDArray[np.intp]:
    """``n`` split in proportion to ``lengths_m`` by largest remainders (ties to the first)."""
    exact = n * lengths_m / lengths_m.sum()
    counts: npt.NDArray[np.intp] = np.floor(exact).astype(np.intp)
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[: n - int(counts.sum())]] += 1
    return counts


def _stations(contour: Contour, m: int, phase: float = 0.0) -> FloatArray:
    """``m`` points at equal arc-length steps along one contour; a closed one's first point is
    ``phase`` steps after its first vertex."""
    length_m = contour.length_m
    if contour.closed:
        s = (np.arange(m) + phase) * (length_m / m)
    elif m == 1:
        s = np.array([length_m / 2])
    else:
        s = np.linspace(0.0, length_m, m)
    seg = contour.segments_m
    seg_len = np.linalg.norm(seg, axis=1)
    starts = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    index = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(seg) - 1)
    along = np.where(seg_len[index] > 0, (s - starts[index]) / seg_len[index], 0.0)
    points: FloatArray = contour.points_m[index] + np.clip(along, 0.0, 1.0)[:, None] * seg[index]
    return points


def _arc_bound(contour: Contour, spacing_m: float) -> int:
    """Most slots whose arc steps are at least ``spacing_m`` (a chord is never longer)."""
    steps = math.floor(contour.length_m / spacing_m * (1 + 1e-12))
    return steps if contour.closed else steps + 1


def _packing_bound(contours: Sequence[Contour], spacing_m: float) -> int:
    """Most points ``spacing_m`` apart that fit in the contours' bounding box: cut the box into
    half-open cubes whose diagonal is the spacing; two points in one cube are closer than it.
    A long scribble has an arc-length bound of thousands; this keeps the count down to what
    the box can hold (counting down from the arc bound took minutes for such a stroke)."""
    points = np.vstack([c.points_m for c in contours])
    side_m = spacing_m * (1 - 1e-9) / math.sqrt(3.0)
    cells = np.floor(np.ptp(points, axis=0) / side_m) + 1
    return int(min(np.prod(cells), np.iinfo(np.int64).max))


def keeps_spacing(slots_m: FloatArray, spacing_m: float) -> bool:
    """True when every two of ``slots_m`` ``(n, 3)`` are at least ``spacing_m`` apart."""
    return min_separation_m(slots_m) >= spacing_m * (1 - 1e-9)


def _plane(contour: Contour) -> tuple[FloatArray, FloatArray]:
    """Origin ``(3,)`` (vertex mean) and two orthonormal in-plane axes ``(2, 3)``; the
    horizontal x and y for a contour with a constant height, so flat figures keep their axes."""
    origin = contour.points_m.mean(axis=0)
    centred = contour.points_m - origin
    if np.ptp(centred[:, 2]) <= MIN_LENGTH_M:
        return origin, np.eye(3)[:2]
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return origin, vt[:2]


def _lattice(lo: FloatArray, hi: FloatArray, pitch_m: float, lattice: Lattice) -> FloatArray:
    """Lattice points ``(m, 2)`` covering ``[lo, hi]``, one of them at the origin."""
    row_m = pitch_m * math.sqrt(3) / 2 if lattice == "hex" else pitch_m
    n_rows = math.ceil(hi[1] / row_m) - math.floor(lo[1] / row_m) + 1
    n_cols = math.ceil(hi[0] / pitch_m) - math.floor(lo[0] / pitch_m) + 3
    if n_rows * n_cols > MAX_LATTICE_POINTS:
        width_m, depth_m = hi[:2] - lo[:2]
        raise InputDataError(
            f"a figure {width_m:.3g} x {depth_m:.3g} m filled {pitch_m:g} m apart needs "
            f"{n_rows * n_cols:.3g} lattice points, more than {MAX_LATTICE_POINTS:.0e}: raise "
            "the spacing or make the figure smaller"
        )
    rows = np.arange(math.floor(lo[1] / row_m), math.ceil(hi[1] / row_m) + 1)
    cols = np.arange(math.floor(lo[0] / pitch_m) - 1, math.ceil(hi[0] / pitch_m) + 2)
    r, c = np.meshgrid(rows, cols, indexing="ij")
    shift = (r % 2) * 0.5 if lattice == "hex" else 0.0
    return np.column_stack([((c + shift) * pitch_m).ravel(), (r * row_m).ravel()])


def _fill_n(
    contours: list[Contour], n: int, spacing_m: float, lattice: Lattice
) -> FloatArray | None:
    best = fill_area(contours, spacing_m, lattice)
    if len(best) < n:
        return None
    lo, hi = spacing_m, spacing_m * math.sqrt(len(best) / n) * 2
    for _ in range(FILL_BISECTIONS):
        mid = 0.5 * (lo + hi)
        trial = fill_area(contours, mid, lattice)
        if len(trial) >= n:
            lo, best = mid, trial
        else:
            hi = mid
    keep = np.floor(np.arange(n) * (len(best) / n)).astype(np.intp)
    chosen: FloatArray = best[keep]
    return chosen
