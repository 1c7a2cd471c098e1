"""Formation files: an SVG drawing's paths as contours, a CSV of explicit slots (issue 12).

* SVG: every shape element (``path``, ``circle``, ``rect``, ``polygon``, ...) with its
  transforms applied, parsed by ``svgelements``; each subpath becomes one :class:`Contour` (closed
  when it ends with ``Z`` or is a closed shape), straight segments by their ends, curves sampled
  at CURVE_SAMPLES points. SVG's y grows downwards; the contours have y upwards (x right, y away
  from the operator), in the drawing's own units, centred on their bounding box: the caller
  scales them (:func:`scale_contours`). ``all_paths=False`` takes the first shape element only.
* CSV: one slot per row, ``x_m,y_m,z_m`` [m] (a header row with those names is optional).

Every problem (not SVG, no shape, a bad number) is one line naming the file and what to do.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.files import read_bytes, read_csv_rows
from swarmpaint.parsing import parse_number
from swarmpaint.swarm.contours import Contour, make_contour

FloatArray = npt.NDArray[np.float64]

CURVE_SAMPLES = 32
"""Points per curved SVG segment (Bezier or arc)."""
CSV_HEADER = ("x_m", "y_m", "z_m")


def read_svg_contours(path: str | Path, all_paths: bool = True) -> list[Contour]:
    """The contours of the SVG file ``path`` (module docstring); InputDataError, one line, for a
    file that is not SVG or has no shape with a length."""
    import svgelements as se  # parses on demand: the CLI stays quick to start

    data = read_bytes(path, "SVG file")
    try:
        svg = se.SVG.parse(io.BytesIO(data))
    except Exception as exc:  # svgelements raises plain parser errors of several kinds
        raise InputDataError(
            f"SVG file {path} cannot be parsed ({type(exc).__name__}): save it as plain SVG"
        ) from None
    shapes = [e for e in svg.elements() if isinstance(e, se.Shape) and not isinstance(e, se.SVG)]
    contours: list[Contour] = []
    for shape in shapes:
        for sub in se.Path(shape).as_subpaths():
            outline = _polyline(se.Path(sub))
            if outline is not None:
                contours.append(make_contour(outline[0], outline[1], f"a path of {path}"))
        if contours and not all_paths:
            break
    if not contours:
        raise InputDataError(f"SVG file {path} has no path or shape with a length: draw one")
    return _centred(contours)


def read_points_csv(path: str | Path) -> FloatArray:
    """Slots ``(k, 3)`` [m] from a CSV of ``x_m,y_m,z_m`` rows; InputDataError naming the line."""
    rows = [row for row in read_csv_rows(path, "formation CSV") if any(c.strip() for c in row)]
    if rows and tuple(c.strip() for c in rows[0]) == CSV_HEADER:
        rows = rows[1:]
    if not rows:
        raise InputDataError(f"formation CSV {path} has no slot rows: write x_m,y_m,z_m per line")
    points = np.empty((len(rows), 3))
    for k, row in enumerate(rows):
        if len(row) != 3:
            raise InputDataError(
                f"formation CSV {path}, slot {k + 1}: {len(row)} columns, expected x_m,y_m,z_m"
            )
        try:
            points[k] = [parse_number(cell) for cell in row]
        except InputDataError as exc:
            raise InputDataError(f"formation CSV {path}, slot {k + 1}: {exc}") from None
    return points


def scale_contours(contours: list[Contour], factor: float) -> list[Contour]:
    """``contours`` scaled by ``factor`` about the origin."""
    return [Contour(c.points_m * factor, c.closed) for c in contours]


def extent_m(contours: list[Contour]) -> float:
    """Largest side [m] of the contours' horizontal bounding box."""
    points = np.vstack([c.points_m for c in contours])
    return float(np.ptp(points[:, :2], axis=0).max())


def _polyline(path: Any) -> tuple[FloatArray, bool] | None:
    """Vertices ``(k, 2)`` of one ``svgelements.Path`` subpath (y flipped) and whether it is
    closed; None when it has no length."""
    import svgelements

    points: list[FloatArray] = []
    closed = False
    for seg in path:
        if isinstance(seg, svgelements.Move):
            points.append(np.array([[seg.end.x, seg.end.y]]))
        elif isinstance(seg, svgelements.Close):
            closed = True
        elif isinstance(seg, svgelements.Line):
            points.append(np.array([[seg.end.x, seg.end.y]]))
        else:
            t = np.linspace(0.0, 1.0, CURVE_SAMPLES + 1)[1:]
            points.append(np.asarray(seg.npoint(t), dtype=np.float64))
    if not points:
        return None
    xy = np.vstack(points)
    xy[:, 1] *= -1.0
    if len(xy) < 2 or float(np.ptp(xy, axis=0).max()) <= 0.0:
        return None
    return xy, closed


def _centred(contours: list[Contour]) -> list[Contour]:
    points = np.vstack([c.points_m for c in contours])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    return [Contour(c.points_m - centre, c.closed) for c in contours]
