"""The shape recogniser and fitter: ideal shapes, moved and noisy, are recognised and fitted; the
fit keeps the stroke's start and direction; free curves stay free; units do not matter."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from swarmpaint.errors import InputDataError
from swarmpaint.experiments.tracing_model import free_curve
from swarmpaint.trajectory.shapes import (
    ShapeFit,
    ShapeKind,
    distances_to_polyline,
    fit_stroke,
    snap_to_grid,
)

Array = npt.NDArray[np.float64]

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
TRIANGLE = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]])
RECTANGLE = np.array([[0.0, 0.0], [1.6, 0.0], [1.6, 1.0], [0.0, 1.0]])
TOLERANCE = 0.03
"""Largest fitting error allowed, as a fraction of the shape's size, with 0.5 % noise."""


def _polygon_stroke(corners: Array, n: int = 300, closed: bool = True) -> Array:
    loop = np.vstack([corners, corners[:1]]) if closed else corners
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(loop, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, loop[:, k]) for k in range(2)])


def _ellipse_stroke(a: float, b: float, n: int = 300, sweep: float = 2 * np.pi) -> Array:
    t = np.linspace(0.0, sweep, n)
    return np.column_stack([a * np.cos(t), b * np.sin(t)])


def _moved(points: Array, angle: float, scale: float, shift: Array) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.asarray(scale * points @ np.array([[c, s], [-s, c]]) + shift, dtype=np.float64)


def _noisy(points: Array, seed: int, fraction: float = 0.005) -> Array:
    size = float(np.linalg.norm(np.ptp(points, axis=0)))
    return points + np.random.default_rng(seed).normal(0.0, fraction * size, points.shape)


def _size(points: Array) -> float:
    return float(np.linalg.norm(np.ptp(points, axis=0)))


def _hausdorff(a: Array, b: Array) -> float:
    return float(max(distances_to_polyline(a, b).max(), distances_to_polyline(b, a).max()))


def _signed_area(p: Array) -> float:
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


off_axis = st.builds(
    lambda deg, quarter: np.deg2rad(deg) + quarter * np.pi / 2,
    st.floats(15.0, 75.0),
    st.integers(0, 3),
)
"""Rotations more than the default snapping angle away from the axes (which snap to them); a
triangle's sides are tested with no snapping (a side near an axis snaps to it)."""
placements = st.tuples(
    off_axis,  # rotation
    st.floats(0.01, 1000.0),  # scale: centimetres to kilometres, metres to pixels
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),  # translation
    st.integers(0, 2**31 - 1),  # noise seed
)


def _placed(points: Array, placement: tuple[float, float, tuple[float, float], int]) -> Array:
    angle, scale, shift, seed = placement
    return _noisy(_moved(points, angle, scale, np.asarray(shift)), seed)


@pytest.mark.parametrize(
    ("corners", "angle_snap_deg"),
    [(SQUARE, 10.0), (TRIANGLE, 0.0), (RECTANGLE, 10.0)],
    ids=["square", "triangle", "rectangle"],
)
@settings(max_examples=25, deadline=None)
@given(placement=placements)
def test_a_polygon_is_recognised_with_its_corners(
    corners: Array, angle_snap_deg: float, placement: tuple[float, float, tuple[float, float], int]
) -> None:
    angle, scale, shift, _ = placement
    true_corners = _moved(corners, angle, scale, np.asarray(shift))
    stroke = _placed(_polygon_stroke(corners), placement)
    fit = fit_stroke(stroke, snap_angle_deg=angle_snap_deg)
    size = _size(true_corners)
    assert fit.kind is ShapeKind.POLYGON
    assert fit.closed
    assert len(fit.corners) == len(corners)
    gaps = np.linalg.norm(fit.corners[:, None, :] - true_corners[None], axis=2).min(axis=1)
    assert gaps.max() < TOLERANCE * size
    assert _hausdorff(fit.points, _polygon_stroke(true_corners)) < TOLERANCE * size
    assert fit.rms_error < TOLERANCE * size


@settings(max_examples=25, deadline=None)
@given(placement=placements, ratio=st.sampled_from([1.0, 0.5]))
def test_a_circle_or_ellipse_is_recognised_and_fitted(
    placement: tuple[float, float, tuple[float, float], int], ratio: float
) -> None:
    angle, scale, shift, _ = placement
    true_shape = _moved(_ellipse_stroke(1.0, ratio, 2000), angle, scale, np.asarray(shift))
    fit = fit_stroke(_placed(_ellipse_stroke(1.0, ratio), placement))
    assert fit.kind is (ShapeKind.CIRCLE if ratio == 1.0 else ShapeKind.ELLIPSE)
    assert fit.closed
    assert fit.corners.shape == (0, 2)
    assert _hausdorff(fit.points, true_shape) < TOLERANCE * _size(true_shape)


@settings(max_examples=25, deadline=None)
@given(placement=placements)
def test_a_line_and_an_arc_are_recognised_open(
    placement: tuple[float, float, tuple[float, float], int],
) -> None:
    angle, scale, shift, _ = placement
    line = np.column_stack([np.linspace(0.0, 1.0, 100), np.zeros(100)])
    arc = _ellipse_stroke(1.0, 1.0, 200, sweep=np.pi)
    for stroke, kind in ((line, ShapeKind.LINE), (arc, ShapeKind.ARC)):
        true_shape = _moved(stroke, angle, scale, np.asarray(shift))
        fit = fit_stroke(_placed(stroke, placement))
        assert fit.kind is kind
        assert not fit.closed
        assert _hausdorff(fit.points, true_shape) < TOLERANCE * _size(true_shape)


@settings(max_examples=30, deadline=None)
@given(
    placement=placements,
    kind=st.sampled_from(["square", "triangle", "circle"]),
    start=st.floats(0.0, 1.0),
    reverse=st.booleans(),
)
def test_the_fit_keeps_the_start_and_the_direction_of_travel(
    placement: tuple[float, float, tuple[float, float], int],
    kind: str,
    start: float,
    reverse: bool,
) -> None:
    shapes = {
        "square": _polygon_stroke(SQUARE, 400),
        "triangle": _polygon_stroke(TRIANGLE, 400),
        "circle": _ellipse_stroke(1.0, 1.0, 400),
    }
    loop = shapes[kind][:-1]
    loop = np.roll(loop, -int(start * len(loop)), axis=0)
    loop = loop[::-1] if reverse else loop
    stroke = _placed(np.vstack([loop, loop[:1]]), placement)
    fit = fit_stroke(stroke)
    size = _size(stroke)
    nearest = float(np.min(np.linalg.norm(fit.points - stroke[0], axis=1)))
    assert np.linalg.norm(fit.points[0] - stroke[0]) == pytest.approx(nearest, abs=1e-3 * size)
    assert nearest < 0.1 * size  # snapping a side upright moves the shape a little at most
    assert_allclose(fit.points[-1], fit.points[0])
    assert np.sign(_signed_area(fit.points)) == np.sign(_signed_area(stroke))
    # every corner, in the fit's order, is met in that order along the stroke
    if len(fit.corners):
        along = [int(np.argmin(np.linalg.norm(stroke - c, axis=1))) for c in fit.corners]
        turns = np.diff(along)
        assert np.sum(turns < 0) <= 1  # increasing, but for the wrap past the start


def test_an_open_stroke_is_fitted_from_its_start_to_its_end() -> None:
    stroke = _polygon_stroke(np.array([[1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]), 200, closed=False)
    fit = fit_stroke(_noisy(stroke, 1, 0.002))
    assert fit.kind is ShapeKind.POLYGON
    assert not fit.closed
    assert_allclose(fit.points[0], [1.0, 1.0], atol=0.02)
    assert_allclose(fit.points[-1], [0.0, 0.0], atol=0.02)
    assert_allclose(fit.corners, [[0.0, 1.0]], atol=0.02)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), noise=st.sampled_from([0.0, 0.005, 0.02]))
def test_a_free_curve_is_never_a_circle_or_an_ellipse(seed: int, noise: float) -> None:
    rng = np.random.default_rng(seed)
    curve = free_curve(rng, 1.0, np.zeros(3))[::10][:, [0, 2]]
    fit = fit_stroke(_noisy(curve, seed, noise))
    assert fit.kind not in (ShapeKind.CIRCLE, ShapeKind.ELLIPSE)
    if fit.kind is ShapeKind.FREE:
        assert fit.points is not curve
        assert_allclose(fit.points, _noisy(curve, seed, noise))


def test_most_free_curves_stay_free() -> None:
    kinds = [
        fit_stroke(free_curve(np.random.default_rng(seed), 1.0, np.zeros(3))[::10][:, [0, 2]]).kind
        for seed in range(100)
    ]
    assert kinds.count(ShapeKind.FREE) >= 90


def test_a_closed_free_blob_is_not_a_circle() -> None:
    t = np.linspace(0.0, 2 * np.pi, 400)
    r = 1.0 + 0.3 * np.cos(2 * t) + 0.2 * np.sin(3 * t)  # a kidney, closed and smooth
    fit = fit_stroke(np.column_stack([r * np.cos(t), r * np.sin(t)]))
    assert fit.kind is ShapeKind.FREE
    assert fit.closed


@settings(max_examples=25, deadline=None)
@given(
    kind=st.sampled_from(["square", "triangle", "circle", "free"]),
    scale=st.floats(1e-3, 1e4),
    seed=st.integers(0, 2**31 - 1),
)
def test_units_do_not_matter_pixels_y_down_or_metres(kind: str, scale: float, seed: int) -> None:
    shapes = {
        "square": _polygon_stroke(SQUARE),
        "triangle": _polygon_stroke(TRIANGLE),
        "circle": _ellipse_stroke(0.5, 0.5),
        "free": free_curve(np.random.default_rng(seed), 1.0, np.zeros(3))[::10][:, [0, 2]],
    }
    metres = _noisy(shapes[kind], seed)
    mirror = np.array([1.0, -1.0])  # screen pixels: y grows downwards
    pixels = metres * mirror * scale + np.array([320.0, 240.0])
    in_m, in_px = fit_stroke(metres), fit_stroke(pixels)
    assert in_px.kind is in_m.kind
    assert in_px.closed == in_m.closed
    back = (in_px.points - np.array([320.0, 240.0])) / scale * mirror
    assert _hausdorff(back, in_m.points) < 1e-6 * _size(metres) + 1e-3 * _size(metres)
    assert in_px.rms_error == pytest.approx(scale * in_m.rms_error, rel=1e-3, abs=1e-9 * scale)


def test_corners_near_a_right_angle_snap_to_it() -> None:
    skewed = np.array([[0.0, 0.0], [1.0, 0.0], [1.1, 1.0], [0.1, 1.0]])  # 84 and 96 degrees
    snapped = fit_stroke(_polygon_stroke(skewed), snap_angle_deg=10.0)
    kept = fit_stroke(_polygon_stroke(skewed), snap_angle_deg=0.0)
    assert _corner_cosines(snapped) == pytest.approx([0.0] * 4, abs=1e-9)
    assert np.max(np.abs(_corner_cosines(kept))) > np.cos(np.deg2rad(86.0))


def _corner_cosines(fit: ShapeFit) -> list[float]:
    sides = np.roll(fit.corners, -1, axis=0) - fit.corners
    unit = sides / np.linalg.norm(sides, axis=1, keepdims=True)
    return list(np.einsum("nk,nk->n", unit, np.roll(unit, -1, axis=0)))


def test_sides_near_horizontal_and_vertical_become_so() -> None:
    tilted = _moved(SQUARE, np.deg2rad(6.0), 1.0, np.zeros(2))
    fit = fit_stroke(_polygon_stroke(tilted), snap_angle_deg=10.0)
    sides = np.roll(fit.corners, -1, axis=0) - fit.corners
    assert np.min(np.abs(sides), axis=1) == pytest.approx([0.0] * 4, abs=1e-9)
    far = fit_stroke(_polygon_stroke(_moved(SQUARE, np.deg2rad(30.0), 1.0, np.zeros(2))))
    far_sides = np.roll(far.corners, -1, axis=0) - far.corners
    assert np.min(np.abs(far_sides), axis=1).min() > 0.3
    base_tilted = np.array([[0.0, 0.0], [1.0, 0.07], [0.5, 1.0]])  # base 4 degrees off level
    triangle = fit_stroke(_polygon_stroke(base_tilted), snap_angle_deg=10.0)
    heights = sorted(triangle.corners[:, 1])
    assert heights[1] - heights[0] == pytest.approx(0.0, abs=1e-9)
    assert heights[2] - heights[0] == pytest.approx(0.965, abs=0.02)


def test_a_nearly_square_rectangle_becomes_a_square_with_its_centre() -> None:
    fit = fit_stroke(_polygon_stroke(np.array([[0.0, 0.0], [1.05, 0.0], [1.05, 1.0], [0.0, 1.0]])))
    sides = np.linalg.norm(np.roll(fit.corners, -1, axis=0) - fit.corners, axis=1)
    assert sides == pytest.approx([1.025] * 4, rel=0.01)
    assert_allclose(fit.corners.mean(axis=0), [0.525, 0.5], atol=0.01)
    wide = fit_stroke(_polygon_stroke(RECTANGLE))
    wide_sides = np.linalg.norm(np.roll(wide.corners, -1, axis=0) - wide.corners, axis=1)
    assert sorted(wide_sides) == pytest.approx([1.0, 1.0, 1.6, 1.6], rel=0.01)


def test_sizes_and_places_snap_to_the_grid_when_close() -> None:
    square = fit_stroke(_polygon_stroke(SQUARE * 0.97), grid=0.5)
    sides = np.linalg.norm(np.roll(square.corners, -1, axis=0) - square.corners, axis=1)
    assert sides == pytest.approx([1.0] * 4, abs=1e-9)
    # sized about its centre (0.485), then moved so that its edges lie on the grid's lines
    assert_allclose(np.sort(square.corners, axis=0), [[0, 0], [0, 0], [1, 1], [1, 1]], atol=1e-9)
    circle = fit_stroke(_ellipse_stroke(0.52, 0.52), grid=0.25)
    radius = np.linalg.norm(circle.points - circle.points[:-1].mean(axis=0), axis=1)
    assert radius == pytest.approx(0.5, abs=1e-4)  # on the chords of a 256-gon
    loose = fit_stroke(_ellipse_stroke(0.62, 0.62), grid=0.25)  # 0.12 from 0.5, 0.13 from 0.75
    assert np.linalg.norm(loose.points[0] - loose.points[:-1].mean(axis=0)) == pytest.approx(
        0.62, abs=0.01
    )


def test_a_triangle_drawn_near_the_grid_gets_its_box_on_the_grid() -> None:
    drawn = TRIANGLE * [1.04, 0.96] + [0.03, 0.52]  # 1.04 m x 0.96 m, 3 cm right, 2 cm up
    fit = fit_stroke(_noisy(_polygon_stroke(drawn), 3), grid=0.5)
    assert fit.kind is ShapeKind.POLYGON
    assert len(fit.corners) == 3
    assert_allclose(fit.points.min(axis=0), [0.0, 0.5], atol=1e-9)
    assert_allclose(fit.points.max(axis=0), [1.0, 1.5], atol=1e-9)


def test_a_shape_away_from_the_grid_lines_is_not_moved_by_the_grid() -> None:
    """Edges and sizes 0.125 m from every multiple of a 0.5 m grid (more than 15 % of a step)."""
    stroke = _noisy(_polygon_stroke(TRIANGLE * 0.75 + [0.375, 0.375]), 5)
    assert_allclose(fit_stroke(stroke, grid=0.5).points, fit_stroke(stroke).points, atol=1e-12)


@pytest.mark.parametrize(
    ("value", "grid", "expected"),
    [(0.97, 0.5, 1.0), (1.1, 0.5, 1.1), (0.2, 0.5, 0.2), (0.44, 0.5, 0.5), (3.0, 0.0, 3.0)],
)
def test_snap_to_grid_takes_multiples_within_15_percent_of_a_step(
    value: float, grid: float, expected: float
) -> None:
    assert snap_to_grid(value, grid) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        ([[0.0, 0.0]], "at least 2 points"),
        ([], "(n, 2)"),
        ([[0.0, 0.0], [np.nan, 1.0]], "point 1 is not finite"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], "(n, 2)"),
        ([["a", "b"], ["c", "d"]], "numbers"),
    ],
)
def test_bad_strokes_raise_input_data_error(points: object, message: str) -> None:
    with pytest.raises(InputDataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        fit_stroke(points)  # type: ignore[arg-type]


def test_a_stroke_that_does_not_move_is_free() -> None:
    fit = fit_stroke([[3.0, 4.0]] * 5)
    assert fit.kind is ShapeKind.FREE
    assert_allclose(fit.points, [[3.0, 4.0]] * 5)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=2, max_size=40))
def test_any_few_points_give_a_fit_never_an_error(points: list[tuple[float, float]]) -> None:
    fit = fit_stroke(points)
    assert fit.kind in ShapeKind
    assert np.all(np.isfinite(fit.points))
    assert len(fit.points) >= 1
    assert np.isfinite(fit.rms_error)


def test_a_two_point_stroke_is_a_line() -> None:
    fit = fit_stroke([[100.0, 100.0], [300.0, 100.0]])
    assert fit.kind is ShapeKind.LINE
    assert_allclose(fit.points[[0, -1]], [[100.0, 100.0], [300.0, 100.0]], atol=1e-9)


@settings(max_examples=150, deadline=None)
@given(
    angles=st.lists(st.floats(0.0, 2 * np.pi), min_size=3, max_size=8, unique=True),
    snap_deg=st.floats(0.0, 45.0),
    grid=st.sampled_from([0.0, 0.1, 0.5]),
    seed=st.integers(0, 2**31 - 1),
)
def test_any_polygon_with_any_snapping_gives_a_fit(
    angles: list[float], snap_deg: float, grid: float, seed: int
) -> None:
    a = np.sort(np.asarray(angles))
    corners = np.column_stack([np.cos(a), np.sin(a)])
    fit = fit_stroke(_noisy(_polygon_stroke(corners), seed), snap_angle_deg=snap_deg, grid=grid)
    assert np.all(np.isfinite(fit.points))
    if fit.closed and fit.kind is not ShapeKind.FREE:
        assert_allclose(fit.points[-1], fit.points[0])


@pytest.mark.parametrize(
    "points",
    [
        [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]],
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1e-9], [0.0, 0.0]],
        np.column_stack([np.r_[np.linspace(0, 1, 100), np.linspace(1, 0, 100)], np.zeros(200)]),
        np.column_stack([np.r_[np.linspace(0, 1, 100), np.linspace(1, 0, 100)]] * 2),
    ],
    ids=["there-and-back", "sliver", "line-out-and-back", "diagonal-out-and-back"],
)
def test_a_degenerate_closed_stroke_gives_a_fit(points: npt.ArrayLike) -> None:
    fit = fit_stroke(points)
    assert np.all(np.isfinite(fit.points))
    assert fit.kind not in (ShapeKind.CIRCLE, ShapeKind.ELLIPSE)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"snap_angle_deg": -1.0}, "snap_angle_deg = -1.0"),
        ({"snap_angle_deg": 60.0}, "0 to 45 degrees"),
        ({"snap_angle_deg": float("nan")}, "snap_angle_deg = nan"),
        ({"grid": -0.5}, "grid = -0.5"),
        ({"grid": float("inf")}, "grid = inf"),
    ],
)
def test_bad_options_raise_input_data_error(options: dict[str, float], message: str) -> None:
    with pytest.raises(InputDataError, match=message):
        fit_stroke(_polygon_stroke(SQUARE), **options)
