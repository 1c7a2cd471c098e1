"""Trial scores (study.scoring): invariants of the tracing and targeting definitions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.errors import InputDataError
from swarmpaint.study.scoring import (
    pattern_polyline,
    targeting_score,
    tracing_score,
)

PATTERNS = st.sampled_from(["square", "circle", "triangle"])


@settings(deadline=None)
@given(PATTERNS, st.floats(0.2, 1.6))
def test_the_ground_truth_itself_scores_zero(name: str, size_m: float) -> None:
    truth = pattern_polyline(name, size_m)
    score = tracing_score(truth, truth, 12.5)
    assert score.max_error_m == pytest.approx(0.0, abs=1e-9)
    assert score.time_s == 12.5


@settings(deadline=None)
@given(PATTERNS, st.floats(0.0, 0.5), st.floats(0.3, 1.5))
def test_a_path_shifted_off_the_plane_by_d_scores_d_everywhere(
    name: str, d: float, size_m: float
) -> None:
    truth = pattern_polyline(name, size_m)
    score = tracing_score(truth + np.array([0.0, d, 0.0]), truth, 1.0)
    for value in (score.max_error_m, score.mean_error_m, score.rmse_m):
        assert value == pytest.approx(d, abs=1e-9)


@settings(deadline=None)
@given(st.floats(0.01, 0.2))
def test_a_square_grown_by_d_has_error_d_and_rmse_between_mean_and_max(d: float) -> None:
    truth = pattern_polyline("square", 1.0)
    center = np.array([0.0, 0.0, 1.0])
    grown = center + (truth - center) * (1.0 + 2.0 * d)
    score = tracing_score(grown, truth, 1.0)
    assert score.max_error_m == pytest.approx(d * np.sqrt(2.0), rel=1e-6)  # the corners
    assert score.mean_error_m == pytest.approx(d, rel=0.1)
    assert score.mean_error_m <= score.rmse_m <= score.max_error_m


def test_patterns_have_the_papers_sizes() -> None:
    square = pattern_polyline("square", 1.0)
    np.testing.assert_allclose(np.ptp(square, axis=0), [1.0, 0.0, 1.0])
    np.testing.assert_allclose(square[0], square[-1])
    circle = pattern_polyline("circle", 1.0)
    np.testing.assert_allclose(np.linalg.norm(circle - [0, 0, 1.0], axis=1), 0.5, atol=1e-12)
    triangle = pattern_polyline("triangle", 1.0)
    np.testing.assert_allclose(triangle[:3], [[0, 0, 1.5], [0.5, 0, 0.5], [-0.5, 0, 0.5]])
    with pytest.raises(InputDataError, match="no built-in pattern 'star'"):
        pattern_polyline("star")


def test_the_path_is_resampled_so_dense_parts_do_not_weigh_more() -> None:
    truth = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    near = np.linspace([0.0, 0.0, 1.0], [0.5, 0.0, 1.0], 500)  # on the line, densely
    far = np.linspace([0.5, 0.0, 1.1], [1.0, 0.0, 1.1], 3)  # 10 cm off, sparsely
    score = tracing_score(np.vstack([near, far]), truth, 1.0)
    assert score.mean_error_m == pytest.approx(0.05, abs=0.005)


positions = st.lists(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 2)), min_size=1, max_size=6
)


@settings(max_examples=50, deadline=None)
@given(positions, st.randoms(use_true_random=False), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_targeting_errors_do_not_depend_on_drone_order(
    targets: list[tuple[float, float, float]], rnd: object, dx: float, dy: float
) -> None:
    t = np.array(targets)
    t[:, 2] = 0.0
    final = t + np.array(
        [dx, dy, 1.0]
    )  # every drone off by (dx, dy), one metre up (height is ignored)
    order = list(range(len(t)))
    rnd.shuffle(order)  # type: ignore[attr-defined]
    a = targeting_score(final, t, 3.0)
    b = targeting_score(final[order], t, 3.0)
    assert b.mean_error_m == pytest.approx(a.mean_error_m, abs=1e-9)
    assert sum(b.drone_errors_m) == pytest.approx(sum(a.drone_errors_m), abs=1e-9)  # ties may
    # swap which drone has which error; the least total is one number
    shift = np.hypot(dx, dy)
    assert a.centroid_error_m == pytest.approx(shift, abs=1e-9)
    assert a.mean_error_m <= shift + 1e-9  # the best assignment is never worse than the given one


def test_targeting_assigns_each_drone_its_nearest_consistent_target() -> None:
    targets = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    final = np.array([[2.1, 0.0, 1.0], [0.0, 0.2, 1.0], [1.0, 0.0, 1.0]])
    score = targeting_score(final, targets, 4.0)
    assert score.assignment == (2, 0, 1)
    np.testing.assert_allclose(score.drone_errors_m, [0.1, 0.2, 0.0], atol=1e-12)
    assert score.mean_error_m == pytest.approx(0.1)
    assert score.max_error_m == pytest.approx(0.2)
    assert score.centroid_error_m == pytest.approx(np.hypot(0.1, 0.2) / 3)
    with pytest.raises(InputDataError, match="one target per drone"):
        targeting_score(final[:2], targets, 1.0)
