"""Formations from contours: spacing, zone, counts and even spread (swarm.contours)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial import cKDTree

from swarmpaint import config
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.contours import (
    Contour,
    check_in_zone,
    contour_slots,
    fill_area,
    how_many_fit,
    make_contour,
    spread_along,
)
from swarmpaint.swarm.safety import goal_bounds


def _min_gap(points: np.ndarray) -> float:
    distances, _ = cKDTree(points).query(points, k=2)
    return float(distances[:, 1].min())


def _ellipse(a_m: float, b_m: float, k: int = 720) -> np.ndarray:
    angle = np.linspace(0, 2 * math.pi, k, endpoint=False)
    return np.column_stack([a_m * np.cos(angle), b_m * np.sin(angle)])


def _star(outer_m: float, inner_m: float, tips: int = 5) -> np.ndarray:
    angle = np.pi / 2 + np.arange(2 * tips) * np.pi / tips
    radius = np.where(np.arange(2 * tips) % 2 == 0, outer_m, inner_m)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


SPACING = st.floats(0.35, 1.0)


@settings(deadline=None, max_examples=30)
@given(
    outer=st.floats(1.0, 6.0), ratio=st.floats(0.3, 0.8), tips=st.integers(3, 7), spacing=SPACING
)
def test_along_a_star_fits_what_how_many_fit_says_and_keeps_the_spacing(
    outer: float, ratio: float, tips: int, spacing: float
) -> None:
    star = make_contour(_star(outer, outer * ratio, tips), closed=True)
    fit = how_many_fit(star, spacing)
    assert fit >= 1
    slots = contour_slots(star, fit, spacing)
    assert slots.shape == (fit, 3)
    if fit > 1:
        assert _min_gap(slots) >= spacing * (1 - 1e-9)
    assert fit <= math.floor(star.length_m / spacing)


@settings(deadline=None, max_examples=30)
@given(
    outer=st.floats(1.0, 5.0), ratio=st.floats(0.3, 0.8), spacing=SPACING, hexagonal=st.booleans()
)
def test_filling_a_star_keeps_the_spacing_and_every_slot_inside(
    outer: float, ratio: float, spacing: float, hexagonal: bool
) -> None:
    from matplotlib.path import Path

    outline = _star(outer, outer * ratio)
    star = make_contour(outline, closed=True)
    lattice = "hex" if hexagonal else "square"
    fit = how_many_fit(star, spacing, fill=True, lattice=lattice)
    assert fit == len(fill_area(star, spacing, lattice))
    if fit == 0:
        return
    for n in {fit, max(1, fit // 2)}:
        slots = contour_slots(star, n, spacing, fill=True, lattice=lattice)
        assert slots.shape == (n, 3)
        assert Path(outline, closed=True).contains_points(slots[:, :2]).all()
        if n > 1:
            assert _min_gap(slots) >= spacing * (1 - 1e-9)


def _arc_positions_m(contour: Contour, points: np.ndarray) -> np.ndarray:
    """Arc length [m] from the first vertex to each point (each lies on a segment)."""
    seg = contour.segments_m
    seg_len = np.linalg.norm(seg, axis=1)
    offset = points[:, None, :] - contour.points_m[None, :, :]
    t = np.clip(np.einsum("pkd,kd->pk", offset, seg) / seg_len**2, 0.0, 1.0)
    miss = np.linalg.norm(offset - t[..., None] * seg[None], axis=2)
    k = miss.argmin(axis=1)
    assert miss[np.arange(len(points)), k].max() < 1e-9
    starts = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    return starts[k] + t[np.arange(len(points)), k] * seg_len[k]


@settings(deadline=None, max_examples=40)
@given(a=st.floats(2.0, 8.0), b=st.floats(2.0, 8.0), spacing=SPACING)
def test_slots_are_spread_evenly_along_the_arc(a: float, b: float, spacing: float) -> None:
    ellipse = make_contour(_ellipse(a, b, k=240), closed=True)
    n = how_many_fit(ellipse, spacing)
    slots = spread_along([ellipse], n)
    arc = _arc_positions_m(ellipse, slots)
    gaps = np.diff(np.append(arc, ellipse.length_m))
    assert gaps.max() / gaps.min() - 1 < 0.01
    assert gaps.min() >= spacing * (1 - 1e-9)


@given(length=st.floats(1.0, 50.0), n=st.integers(2, 200))
def test_an_open_line_has_its_ends_as_slots_and_equal_gaps(length: float, n: int) -> None:
    line = make_contour([[0.0, 0.0, 1.0], [length, 0.0, 1.0]], closed=False)
    slots = spread_along([line], n)
    assert_allclose(slots[[0, -1], 0], [0.0, length], atol=1e-9)
    assert_allclose(np.diff(slots[:, 0]), length / (n - 1), rtol=1e-9)
    assert_allclose(slots[:, 2], 1.0)


def test_a_square_outline_at_its_side_length_holds_one_slot_per_metre() -> None:
    square = make_contour([[0, 0], [4, 0], [4, 4], [0, 4]], closed=True)
    assert how_many_fit(square, 1.0) == 16
    slots = contour_slots(square, 16, 1.0)
    assert _min_gap(slots) == pytest.approx(1.0)


def test_corners_lower_the_count_below_the_arc_bound() -> None:
    # A thin spike: its two sides are 0.2 m apart, so slots on both sides would be too close.
    spike = make_contour([[0, 0], [10, 0.1], [0, 0.2]], closed=True)
    fit = how_many_fit(spike, 0.5)
    assert fit < math.floor(spike.length_m / 0.5)
    assert _min_gap(contour_slots(spike, fit, 0.5)) >= 0.5


def test_two_contours_share_the_drones_by_length() -> None:
    big = make_contour(_ellipse(4.0, 4.0), closed=True)
    small = make_contour(_ellipse(1.0, 1.0) + np.array([20.0, 0.0]), closed=True)
    slots = spread_along([big, small], 50)
    assert (slots[:, 0] < 10).sum() == 40


def test_a_3d_contour_is_filled_in_its_own_plane() -> None:
    square = np.array([[0, 0, 0], [3, 0, 3], [3, 3, 3], [0, 3, 0]], dtype=float)
    points = fill_area(make_contour(square, closed=True), 0.5)
    assert len(points) > 10
    normal = np.cross(square[1] - square[0], square[3] - square[0])
    assert_allclose((points - square[0]) @ normal, 0.0, atol=1e-9)


def test_too_many_drones_are_refused_naming_how_many_fit() -> None:
    circle = make_contour(_ellipse(1.0, 1.0), closed=True)
    fit = how_many_fit(circle, 0.5)
    with pytest.raises(InputDataError, match=rf"\({fit} do\)"):
        contour_slots(circle, fit + 1, 0.5)
    with pytest.raises(InputDataError, match="inside the figure"):
        contour_slots(circle, 1000, 0.5, fill=True)


@pytest.mark.parametrize(
    ("points", "closed", "message"),
    [
        ([[0, 0], [0, 0]], False, "degenerate"),
        ([[0, 0], [1, 0], [0, 0]], True, "degenerate"),
        ([[0, 0], [float("nan"), 1]], False, "finite"),
        ([[0, 0], [1e308, 1e308]], False, r"beyond ±1e\+12"),
        ([[0, 0, 0, 0]], False, r"\(k, 2\) or \(k, 3\)"),
    ],
)
def test_degenerate_contours_are_refused(points: list, closed: bool, message: str) -> None:
    with pytest.raises(InputDataError, match=message):
        make_contour(points, closed)


def test_a_flat_or_open_figure_cannot_be_filled() -> None:
    with pytest.raises(InputDataError, match="no area"):
        fill_area(make_contour([[0, 0], [1, 0], [2, 0]], closed=True), 0.3)
    with pytest.raises(InputDataError, match="closed contour"):
        fill_area(make_contour([[0, 0], [1, 0], [1, 1]], closed=False), 0.3)


@settings(deadline=None, max_examples=20)
@given(radius=st.floats(0.3, 3.0))
def test_slots_outside_the_geofence_are_refused_and_inside_accepted(radius: float) -> None:
    cfg = config.Config().replace("zone", size_x_m=4.0, size_y_m=4.0)
    circle = make_contour(_ellipse(radius, radius), closed=True)
    slots = spread_along([circle], 12) + np.array([0.0, 0.0, 1.0])
    lo, hi = goal_bounds(cfg)
    inside = bool(np.all(slots >= lo) and np.all(slots <= hi))
    if inside:
        check_in_zone(slots, cfg)
    else:
        with pytest.raises(InputDataError, match="outside the geofence"):
            check_in_zone(slots, cfg)


def test_a_circle_inside_a_circle_fills_a_ring() -> None:
    outer = make_contour(_ellipse(5.0, 5.0), closed=True)
    inner = make_contour(_ellipse(3.0, 3.0), closed=True)
    ring = fill_area([outer, inner], 0.4)
    radius = np.linalg.norm(ring[:, :2], axis=1)
    assert radius.min() >= 3.0 - 1e-6
    assert radius.max() <= 5.0 + 1e-6
    area_per_point = 0.4**2 * math.sqrt(3) / 2
    assert len(ring) == pytest.approx(math.pi * (25 - 9) / area_per_point, rel=0.05)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), closed=st.booleans())
def test_a_scribble_fits_as_many_as_counting_down_from_its_arc_length_says(
    seed: int, closed: bool
) -> None:
    """The count starts at what the figure's box can hold, not at the scribble's arc-length
    bound (hundreds here), and is the same as counting down from the arc-length bound."""
    from swarmpaint.swarm.contours import _arc_bound, keeps_spacing, spread_along

    points = np.random.default_rng(seed).uniform(0.0, 1.0, (60, 2))
    contour = make_contour(points, closed)
    spacing = 0.35
    brute = next(
        (
            n
            for n in range(_arc_bound(contour, spacing), 0, -1)
            if keeps_spacing(spread_along([contour], n), spacing)
        ),
        0,
    )
    assert how_many_fit(contour, spacing) == brute
    assert brute <= 5 * 5  # the 1 m box in cubes of 0.35 m diagonal (0.20 m sides): 5 x 5


def test_a_long_zigzag_gets_a_count_that_fits_close_to_the_largest() -> None:
    """Far below its bound (the zigzag's legs come close at every turn), the count is found by
    doubling steps and bisection: it fits, and is within 1 % of the largest found by counting
    down one by one."""
    from swarmpaint.swarm.contours import EXACT_CHECKS, _arc_bound, keeps_spacing, spread_along

    x = np.linspace(0.0, 20.0, 300)
    contour = make_contour(np.column_stack([x, 2.0 * np.sign(np.sin(x * 2.0))]), closed=False)
    spacing = 0.35
    bound = _arc_bound(contour, spacing)
    brute = next(
        n for n in range(bound, 0, -1) if keeps_spacing(spread_along([contour], n), spacing)
    )
    assert bound - brute > EXACT_CHECKS  # the case this is about
    fit = how_many_fit(contour, spacing)
    assert keeps_spacing(spread_along([contour], fit), spacing)
    assert 0.99 * brute <= fit <= brute
    assert len(contour_slots(contour, fit, spacing)) == fit


def test_a_figure_eight_is_filled_in_both_lobes() -> None:
    """Its lobes' signed areas cancel, yet it has two insides (even-odd)."""
    t = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    eight = make_contour(np.column_stack([2.0 * np.sin(t), 1.5 * np.sin(t) * np.cos(t)]), True)
    slots = fill_area(eight, 0.3)
    assert (slots[:, 0] < -0.3).sum() > 5
    assert (slots[:, 0] > 0.3).sum() > 5
    assert abs(int((slots[:, 0] < 0).sum()) - int((slots[:, 0] > 0).sum())) <= 3


@pytest.mark.parametrize("n", [40, 100, 500])
def test_an_outline_with_a_cusp_grows_by_a_constant_factor_not_with_the_drones(n: int) -> None:
    """The bundled heart's notch is a cusp at its first vertex: a slot there had a neighbour on
    each side almost on it, and the figure grew 2.8x (40 drones) to 16x (500) beyond what its
    length needs, hundreds of metres. Slots turned to straddle the cusp need 2x at any count."""
    from importlib import resources

    from swarmpaint.swarm.formation_files import read_svg_contours
    from swarmpaint.swarm.shows import Formation, normalized

    heart = resources.files("swarmpaint") / "data" / "shows" / "heart.svg"
    contours = tuple(normalized(read_svg_contours(str(heart))))
    outline = Formation("heart.svg", 0.6, False, 0.0, np.zeros(3), contours=contours)
    length_needs_m = n * 0.6 / sum(c.length_m for c in contours)
    size_m = outline.fitting_size_m(n)
    assert size_m <= 2.1 * length_needs_m
    assert _min_gap(outline.slots(n)) >= 0.6 - 1e-9


@pytest.mark.parametrize(
    ("drawing", "closed"),
    [
        ("M0 0 L100 0 M0 0 L0 100", False),  # an L as two strokes from its corner
        ("M100 0 L0 0 M0 100 L0 0", False),  # ... drawn towards it
        ("M0 0 L100 0 M100 0 L100 100 M100 100 L0 100 M0 100 L0 0", True),  # a square of 4
    ],
)
def test_strokes_that_meet_end_to_end_are_one_outline(
    tmp_path: Path, drawing: str, closed: bool
) -> None:
    """Two strokes' ends on one point put two slots on it at any size: the L was refused for
    10 drones ("its outlines lie too close together") that it holds drawn as one stroke."""
    from swarmpaint.swarm.formation_files import read_svg_contours
    from swarmpaint.swarm.shows import Formation, normalized

    svg = tmp_path / "strokes.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{drawing}"/></svg>')
    (contour,) = read_svg_contours(svg)
    assert contour.closed is closed
    assert contour.length_m == pytest.approx(200.0 if not closed else 400.0)
    figure = Formation(
        "strokes", 0.6, False, 0.0, np.zeros(3), contours=tuple(normalized([contour]))
    )
    assert _min_gap(figure.slots(10)) >= 0.6 - 1e-9
