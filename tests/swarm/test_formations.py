"""Formation slots: count, centre, spacing and rotation for every shape."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.distance import pdist

from swarmpaint.errors import InputDataError
from swarmpaint.swarm.formations import Figure, Shape, as_layout, formation_slots

shapes = st.sampled_from(list(Shape))
centres = st.tuples(*(st.floats(-5.0, 5.0),) * 2, st.floats(0.2, 3.0))


@settings(max_examples=150, deadline=None)
@given(
    shape=shapes,
    n=st.integers(1, 60),
    centre=centres,
    spacing=st.floats(0.1, 3.0),
    rotation=st.floats(-7.0, 7.0),
)
def test_slots_are_centred_level_and_at_least_spacing_apart(
    shape: Shape, n: int, centre: tuple[float, float, float], spacing: float, rotation: float
) -> None:
    slots = formation_slots(shape, n, centre, spacing, rotation)
    assert slots.shape == (n, 3)
    assert_allclose(slots.mean(axis=0), centre, atol=1e-9)
    assert_allclose(slots[:, 2], centre[2], atol=1e-12)
    if n > 1:
        expected = spacing * math.sqrt(2) if (shape is Shape.SQUARE and n == 2) else spacing
        assert pdist(slots).min() == pytest.approx(expected, rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    shape=shapes, n=st.integers(2, 40), spacing=st.floats(0.1, 3.0), rotation=st.floats(-7.0, 7.0)
)
def test_rotation_turns_about_the_vertical_axis_through_the_centre(
    shape: Shape, n: int, spacing: float, rotation: float
) -> None:
    centre = np.array([0.7, -0.4, 1.2])
    base = formation_slots(shape, n, centre, spacing, 0.0) - centre
    turned = formation_slots(shape, n, centre, spacing, rotation) - centre
    c, s = math.cos(rotation), math.sin(rotation)
    expected = base @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    assert_allclose(turned, expected, atol=1e-9)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_square_nearest_gap_is_the_spacing_except_two_diagonal_corners(n: int) -> None:
    slots = formation_slots(Shape.SQUARE, n, [0.0, 0.0, 1.0], 1.0)
    assert pdist(slots).min() == pytest.approx(math.sqrt(2) if n == 2 else 1.0)


def test_line_is_evenly_spaced_along_x() -> None:
    slots = formation_slots(Shape.LINE, 4, [0.0, 0.0, 1.0], 0.5)
    assert_allclose(slots[:, 0], [-0.75, -0.25, 0.25, 0.75])
    assert_allclose(slots[:, 1], 0.0)


def test_line_rotated_a_quarter_turn_lies_along_y() -> None:
    slots = formation_slots(Shape.LINE, 3, [0.0, 0.0, 1.0], 0.5, math.pi / 2)
    assert_allclose(slots[:, 0], 0.0, atol=1e-12)
    assert_allclose(np.sort(slots[:, 1]), [-0.5, 0.0, 0.5])


def test_triangle_of_three_is_equilateral_with_apex_forward() -> None:
    slots = formation_slots(Shape.TRIANGLE, 3, [0.0, 0.0, 1.0], 1.0)
    assert_allclose(pdist(slots), [1.0, 1.0, 1.0])
    assert np.argmax(slots[:, 1]) == 0
    assert slots[0, 0] == pytest.approx(0.0, abs=1e-12)


def test_triangle_of_six_has_rows_of_one_two_three() -> None:
    slots = formation_slots(Shape.TRIANGLE, 6, [0.0, 0.0, 1.0], 1.0)
    rows = np.unique(np.round(slots[:, 1], 9))
    assert rows.size == 3
    counts = sorted(int(np.sum(np.isclose(slots[:, 1], y))) for y in rows)
    assert counts == [1, 2, 3]
    assert_allclose(np.diff(rows), math.sqrt(3) / 2)


def test_square_of_eight_is_a_hollow_square_with_corners() -> None:
    slots = formation_slots(Shape.SQUARE, 8, [0.0, 0.0, 1.0], 0.5)
    assert_allclose(np.abs(slots[:, :2]).max(axis=1), 0.5)
    corners = np.all(np.isclose(np.abs(slots[:, :2]), 0.5), axis=1)
    assert corners.sum() == 4


def test_circle_chord_between_neighbours_is_the_spacing() -> None:
    n, spacing = 7, 0.6
    slots = formation_slots(Shape.CIRCLE, n, [1.0, 1.0, 1.0], spacing)
    radius = np.linalg.norm(slots[:, :2] - 1.0, axis=1)
    assert_allclose(radius, spacing / (2 * math.sin(math.pi / n)))
    assert_allclose(np.linalg.norm(np.diff(slots, axis=0, append=slots[:1]), axis=1), spacing)


def test_grid_of_nine_is_three_by_three() -> None:
    slots = formation_slots(Shape.GRID, 9, [0.0, 0.0, 1.0], 0.5)
    assert_allclose(np.unique(np.round(slots[:, 0], 9)), [-0.5, 0.0, 0.5])
    assert_allclose(np.unique(np.round(slots[:, 1], 9)), [-0.5, 0.0, 0.5])


def test_shape_names_are_accepted_as_strings() -> None:
    assert_allclose(
        formation_slots("circle", 4, [0, 0, 1], 1.0),
        formation_slots(Shape.CIRCLE, 4, [0, 0, 1], 1.0),
    )


@pytest.mark.parametrize(
    ("shape", "n", "centre", "spacing", "match"),
    [
        ("star", 3, [0, 0, 1], 0.5, "unknown formation shape"),
        ("line", 0, [0, 0, 1], 0.5, "at least one drone"),
        ("line", 3, [0, 0], 0.5, "3 finite numbers"),
        ("line", 3, [0, 0, 1], 0.0, "positive"),
        ("line", 3, [0, 0, 1], float("nan"), "positive"),
    ],
)
def test_bad_formation_requests_say_what_is_wrong(
    shape: str, n: int, centre: list[float], spacing: float, match: str
) -> None:
    with pytest.raises(InputDataError, match=match):
        formation_slots(shape, n, centre, spacing)


figure_slots = st.integers(2, 30).flatmap(
    lambda n: st.lists(st.tuples(*(st.floats(-3.0, 3.0),) * 3), min_size=n, max_size=n, unique=True)
)


@settings(max_examples=100, deadline=None)
@given(slots=figure_slots, rotation=st.floats(-7.0, 7.0), scale=st.floats(0.2, 3.0))
def test_a_figure_gives_back_its_slots_and_scales_and_turns_like_a_shape(
    slots: list[tuple[float, float, float]], rotation: float, scale: float
) -> None:
    points = np.array(slots)
    if pdist(points).min() < 1e-3:
        return  # two slots in one place are not a figure
    figure, spacing = Figure.from_slots(points)
    assert pdist(figure.unit_m).min() == pytest.approx(1.0)
    centre = points.mean(axis=0)
    assert_allclose(formation_slots(figure, len(points), centre, spacing), points, atol=1e-9)
    turned = formation_slots(figure, len(points), centre, scale * spacing, rotation)
    # Turning about the vertical axis and scaling: heights scale, distances scale, mean stays.
    assert_allclose(turned.mean(axis=0), centre, atol=1e-9)
    assert_allclose(turned[:, 2] - centre[2], scale * (points[:, 2] - centre[2]), atol=1e-9)
    assert_allclose(pdist(turned), scale * pdist(points), rtol=1e-9, atol=1e-9)


def test_a_figure_is_refused_for_another_swarm_size_and_without_two_slots() -> None:
    figure, _ = Figure.from_slots([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    with pytest.raises(InputDataError, match="has 3 slots, not 4"):
        formation_slots(figure, 4, np.zeros(3), 1.0)
    with pytest.raises(InputDataError, match="two or more distinct slots"):
        Figure.from_slots([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    assert as_layout(figure) is figure
    assert as_layout("circle") is Shape.CIRCLE
