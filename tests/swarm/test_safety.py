"""Safety measures: geofence box, minimum separation and close pairs against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose
from scipy.spatial.distance import pdist

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.safety import (
    SeparationMonitor,
    count_close_pairs,
    geofence_bounds,
    min_separation_m,
    outside_geofence,
)


def test_geofence_is_the_zone_inset_by_the_margin_with_the_ground_as_floor() -> None:
    lo, hi = geofence_bounds(ZoneConfig(size_x_m=4.0, size_y_m=3.0, size_z_m=2.5, margin_m=0.2))
    assert_allclose(lo, [-1.8, -1.3, 0.0])
    assert_allclose(hi, [1.8, 1.3, 2.3])


def test_outside_geofence_flags_each_wall() -> None:
    zone = ZoneConfig()
    points = [[0, 0, 1], [0.95, 0, 1], [0, -0.95, 1], [0, 0, 1.95], [0, 0, -0.01], [0.9, 0.9, 0.0]]
    assert outside_geofence(points, zone).tolist() == [False, True, True, True, True, False]


points = arrays(np.float64, st.tuples(st.integers(2, 40), st.just(3)), elements=st.floats(-2, 2))


@settings(max_examples=80, deadline=None)
@given(positions=points, distance=st.floats(0.01, 2.0))
def test_separation_and_close_pairs_match_all_pairs(positions: np.ndarray, distance: float) -> None:
    d = pdist(positions)
    assert min_separation_m(positions) == pytest.approx(d.min(), abs=1e-12)
    assert count_close_pairs(positions, distance) == int(np.sum(d < distance))


def test_fewer_than_two_drones_have_infinite_separation() -> None:
    assert min_separation_m(np.zeros((1, 3))) == float("inf")
    assert count_close_pairs(np.zeros((1, 3)), 1.0) == 0


def test_pairs_exactly_at_the_distance_are_not_close() -> None:
    assert count_close_pairs([[0, 0, 0], [0.3, 0, 0]], 0.3) == 0
    assert count_close_pairs([[0, 0, 0], [0.2999, 0, 0]], 0.3) == 1


def test_bad_shape_is_rejected() -> None:
    with pytest.raises(InputDataError, match=r"\(n, 3\)"):
        min_separation_m(np.zeros((4, 2)))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 80), spread=st.floats(0.5, 20.0))
def test_separation_monitor_is_exact_tick_after_tick(seed: int, n: int, spread: float) -> None:
    rng = np.random.default_rng(seed)
    positions = rng.uniform(0.0, spread, (n, 3))
    monitor = SeparationMonitor(radius_m=0.9)
    for _ in range(12):
        assert monitor(positions) == pytest.approx(pdist(positions).min(), rel=1e-12)
        positions = positions + rng.normal(0.0, 0.05, positions.shape)


def test_separation_monitor_grows_its_radius_for_a_sparse_swarm() -> None:
    positions = np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [0.0, 4.0, 1.0]])
    monitor = SeparationMonitor(radius_m=0.9)
    assert monitor(positions) == pytest.approx(3.0)
    assert monitor.radius_m > 3.0
    assert monitor(positions) == pytest.approx(3.0)
    assert monitor(positions[:1]) == float("inf")
    dense = np.array([[0.0, 0.0, 1.0], [0.4, 0.0, 1.0], [0.0, 0.4, 1.0]])
    assert monitor(dense) == pytest.approx(0.4)
    assert monitor.radius_m == pytest.approx(0.9)
