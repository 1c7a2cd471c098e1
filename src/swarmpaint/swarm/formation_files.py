"""Formation files: an SVG drawing's paths or an image's figure as contours, a CSV of explicit
slots (issue 12).

* SVG: every shape element (``path``, ``circle``, ``rect``, ``polygon``, ...) with its
  transforms applied, parsed by ``svgelements``; each subpath becomes one :class:`Contour` (closed
  when it ends with ``Z`` or is a closed shape), straight segments by their ends, curves sampled
  at CURVE_SAMPLES points. SVG's y grows downwards; the contours have y upwards (x right, y away
  from the operator), in the drawing's own units, centred on their bounding box: the caller
  scales them (:func:`scale_contours`). ``all_paths=False`` takes the first shape element only.
* Image (PNG, JPEG, BMP, WebP; a logo, a silhouette): decoded by OpenCV. The figure is the
  opaque part (alpha at least half) of an image with transparent pixels (none, when all are),
  else the side of Otsu's threshold that is not the background (the one that covers most of the
  image's border): dark on light or light on dark both work. Each boundary of the figure (outer
  outlines and holes, ``cv2.findContours``) is a closed contour, simplified to within
  SIMPLIFY_FRACTION of the image's size; specks smaller than MIN_AREA_FRACTION of the image are
  left out. Filled by the even-odd rule, a letter's hole stays
  empty. The contours are in pixels, y up, centred, like an SVG's.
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
from swarmpaint.files import check_image_header, read_bytes, read_csv_rows
from swarmpaint.parsing import parse_number
from swarmpaint.swarm.contours import Contour, make_contour

FloatArray = npt.NDArray[np.float64]

CURVE_SAMPLES = 32
"""Points per curved SVG segment (Bezier or arc)."""
MAX_SVG_ELEMENTS = 20_000
"""Most elements an SVG may draw, ``<use>`` references expanded: a logo has hundreds."""
MAX_USE_DEPTH = 200
"""Deepest nesting of elements and ``<use>`` references that is counted."""
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp")
"""Image files a formation can be read from."""
SIMPLIFY_FRACTION = 0.002
"""An image's outlines keep within this share of its larger side of the traced boundary."""
MIN_AREA_FRACTION = 0.001
"""An image's outlines enclosing less than this share of its area are specks, left out."""
MAX_TRACE_PX = 2000
"""A larger image's figure is traced at this size on its longer side (a figure needs no more
detail than this to place drones, and tracing memory grows with the pixels)."""
CSV_HEADER = ("x_m", "y_m", "z_m")


def read_svg_contours(path: str | Path, all_paths: bool = True) -> list[Contour]:
    """The contours of the SVG file ``path`` (module docstring); InputDataError, one line, for a
    file that is not SVG or has no shape with a length."""
    import svgelements as se  # parses on demand: the CLI stays quick to start

    data = read_bytes(path, "SVG file")
    _check_svg_size(data, path)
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
    return _centred(joined_strokes(contours, f"a path of {path}"))


JOIN_TOLERANCE = 1e-6
"""Stroke ends closer than this share of the figure's size are one point (:func:`joined_strokes`)."""


def joined_strokes(contours: list[Contour], what: str) -> list[Contour]:
    """``contours`` with open ones that meet end to end chained into one (closed where the chain
    comes back to its start): a corner or a letter drawn as several strokes. Each stroke has a
    slot at each of its ends, so two strokes that meet put two drones on one point at any size."""
    strokes = [c.points_m for c in contours if not c.closed]
    if len(strokes) < 2:
        return contours
    size_m = float(np.max(np.ptp(np.vstack([c.points_m for c in contours]), axis=0)))
    tolerance_m = JOIN_TOLERANCE * size_m

    def key(point: FloatArray) -> tuple[int, ...]:
        return tuple(int(v) for v in np.round(point / tolerance_m))

    ends: dict[tuple[int, ...], list[tuple[int, bool]]] = {}
    for k, stroke in enumerate(strokes):
        ends.setdefault(key(stroke[0]), []).append((k, True))
        ends.setdefault(key(stroke[-1]), []).append((k, False))
    used = [False] * len(strokes)
    out = [c for c in contours if c.closed]
    for k, stroke in enumerate(strokes):
        if used[k]:
            continue
        used[k], chain = True, stroke
        for _ in range(2):  # on from its end, then (turned round) on from its start
            while (j := _unused_at(ends.get(key(chain[-1]), []), used)) is not None:
                used[j[0]] = True
                chain = np.vstack([chain, (strokes[j[0]] if j[1] else strokes[j[0]][::-1])[1:]])
            chain = chain[::-1]
        loop = len(chain) > 3 and key(chain[0]) == key(chain[-1])
        out.append(make_contour(chain[:-1] if loop else chain, loop, what))
    return out


def _unused_at(here: list[tuple[int, bool]], used: list[bool]) -> tuple[int, bool] | None:
    """The first stroke end at a point whose stroke is not chained yet."""
    return next(((k, start) for k, start in here if not used[k]), None)


def _check_svg_size(data: bytes, path: str | Path) -> None:
    """InputDataError when the SVG would draw more than :data:`MAX_SVG_ELEMENTS` elements once
    every ``<use>`` is expanded: a 2 KB file of uses of uses draws millions, and svgelements
    expands them all in memory. Counted on Python's own XML tree (expat refuses entity bombs);
    a file it cannot read, or nests too deeply to count, is left to svgelements and its error."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(data)
    except ET.ParseError:
        return
    by_id = {e.get("id"): e for e in root.iter() if e.get("id")}
    drawn: dict[int, int] = {}

    def count(element: ET.Element, depth: int) -> int:
        if id(element) in drawn:
            return drawn[id(element)]
        if depth > MAX_USE_DEPTH:  # a <use> of itself, or a chain no drawing needs
            return MAX_SVG_ELEMENTS + 1
        n = 1 + sum(count(child, depth + 1) for child in element)
        if element.tag.rsplit("}", 1)[-1] == "use":
            href = element.get("{http://www.w3.org/1999/xlink}href") or element.get("href") or ""
            used = by_id.get(href.removeprefix("#"))
            if used is not None:
                n += count(used, depth + 1)
        drawn[id(element)] = n = min(n, MAX_SVG_ELEMENTS + 1)
        return n

    try:
        total = count(root, 0)
    except RecursionError:
        return
    if total > MAX_SVG_ELEMENTS:
        raise InputDataError(
            f"SVG file {path} draws more than {MAX_SVG_ELEMENTS} elements, or nests them deeper "
            f"than {MAX_USE_DEPTH} levels, once its <use> references are expanded: simplify it"
        )


def read_image_contours(path: str | Path) -> list[Contour]:
    """The outlines of the figure in the image file ``path`` (module docstring); InputDataError,
    one line, for a file that is not an image or shows no figure."""
    import cv2  # loaded on demand, as svgelements: the CLI stays quick to start

    data = read_bytes(path, "image file")
    check_image_header(data, "image file", path)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None or image.size == 0:
        raise InputDataError(f"image file {path} cannot be decoded: save it as PNG or JPEG")
    mask, px = _traceable(_figure_mask(image))
    height, width = mask.shape
    found, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    contours: list[Contour] = []
    for boundary in found:
        if cv2.contourArea(boundary) < MIN_AREA_FRACTION * height * width:
            continue
        simple = cv2.approxPolyDP(boundary, SIMPLIFY_FRACTION * max(height, width), True)
        xy = simple.reshape(-1, 2).astype(np.float64) * px
        if len(xy) >= 3:
            xy[:, 1] *= -1.0
            contours.append(make_contour(xy, True, f"an outline of {path}"))
    if not contours:
        raise InputDataError(
            f"image file {path} shows no filled figure covering {MIN_AREA_FRACTION:.1%} of it "
            f"and wider than {SIMPLIFY_FRACTION:.1%} of its size (lines are too thin): draw a "
            "filled figure, dark on light, light on dark, or opaque on transparent"
        )
    return _centred(contours)


def _traceable(mask: npt.NDArray[np.uint8]) -> tuple[npt.NDArray[np.uint8], float]:
    """The figure mask at most :data:`MAX_TRACE_PX` on its longer side, without the specks and
    pinholes that tracing leaves out (smaller than :data:`MIN_AREA_FRACTION` of the image), and
    the image pixels per mask pixel. Traced as it is, a PNG of 93 KB of specks took 7 GB."""
    import cv2

    px = max(mask.shape) / MAX_TRACE_PX
    if px > 1.0:
        size = (max(round(mask.shape[1] / px), 1), max(round(mask.shape[0] / px), 1))
        smaller = cv2.resize(mask, size, interpolation=cv2.INTER_AREA)
        mask = np.where(smaller >= 128, 255, 0).astype(np.uint8)
    px = max(px, 1.0)
    least_px = MIN_AREA_FRACTION * mask.size
    for value in (255, 0):  # specks of the figure, then pinholes in it
        _, labels, stats, _ = cv2.connectedComponentsWithStats((mask == value).astype(np.uint8))
        small = stats[:, cv2.CC_STAT_AREA] < least_px
        small[0] = False  # label 0: everything else
        mask[small[labels]] = 255 - value
    return mask, px


def _figure_mask(image: npt.NDArray[Any]) -> npt.NDArray[np.uint8]:
    """255 where the figure is, 0 elsewhere (module docstring)."""
    import cv2

    if image.ndim == 3 and image.shape[2] == 4:
        full = np.iinfo(image.dtype).max if image.dtype.kind in "ui" else 1.0
        opaque = image[:, :, 3] >= 0.5 * full
        if not opaque.all():  # transparency draws the figure (nothing, when all of it is clear)
            return np.where(opaque, 255, 0).astype(np.uint8)
    gray = image if image.ndim == 2 else cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2GRAY)
    # 16-bit or float images are spread to 0..255 first
    levels = gray if gray.dtype == np.uint8 else cv2.normalize(gray, None, 0, 255, cv2.NORM_MINMAX)
    _, dark = cv2.threshold(
        levels.astype(np.uint8), 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU
    )
    border = np.concatenate([dark[0], dark[-1], dark[:, 0], dark[:, -1]])
    return np.asarray(dark if border.mean() < 127.5 else 255 - dark, dtype=np.uint8)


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
