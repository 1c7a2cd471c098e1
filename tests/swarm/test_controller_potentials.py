"""The paper's potentials: closed form, finite-difference gradients, sparse equals dense."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose

from swarmpaint.swarm import potentials

K_A, K_R, R0 = 1.0, 30.0, 0.45


@given(d=st.floats(1e-3, 0.45))
def test_printed_repulsion_equals_its_closed_form(d: float) -> None:
    printed = 0.5 * K_R * (1 / d - 1 / R0) ** 2 * d**2
    assert potentials.repulsive_potential(d, K_R, R0) == pytest.approx(printed, rel=1e-9)
    assert potentials.repulsive_potential(d, K_R, R0) == pytest.approx(
        0.5 * K_R * (1 - d / R0) ** 2
    )


def test_repulsion_vanishes_beyond_r0_and_is_bounded_at_contact() -> None:
    assert potentials.repulsive_potential([0.46, 1.0], K_R, R0).tolist() == [0.0, 0.0]
    assert potentials.repulsive_push(0.0, K_R, R0) == pytest.approx(K_R / R0)
    assert potentials.repulsive_push(R0, K_R, R0) == pytest.approx(0.0)


@given(d=st.floats(0.01, 0.44))
def test_push_is_minus_the_derivative_of_the_potential(d: float) -> None:
    h = 1e-6
    derivative = (
        potentials.repulsive_potential(d + h, K_R, R0)
        - potentials.repulsive_potential(d - h, K_R, R0)
    ) / (2 * h)
    assert potentials.repulsive_push(d, K_R, R0) == pytest.approx(-derivative, rel=1e-5, abs=1e-6)


cluster = arrays(np.float64, (6, 3), elements=st.floats(-0.4, 0.4))


@settings(max_examples=60, deadline=None)
@given(
    positions=cluster,
    goals=cluster,
    obstacles=arrays(np.float64, (3, 3), elements=st.floats(-0.5, 0.5)),
)
def test_total_gradient_matches_finite_differences(
    positions: np.ndarray, goals: np.ndarray, obstacles: np.ndarray
) -> None:
    pairs = potentials.neighbour_pairs(positions, 1.0, obstacles)
    if np.any(np.abs(pairs.d_m - R0) < 1e-3) or np.any(pairs.d_m < 1e-2):
        return
    grad = potentials.total_gradient(positions, goals, K_A, K_R, R0, obstacles)
    h = 1e-6
    numeric = np.zeros_like(positions)
    for index in np.ndindex(*positions.shape):
        plus, minus = positions.copy(), positions.copy()
        plus[index] += h
        minus[index] -= h
        numeric[index] = (
            potentials.total_potential(plus, goals, K_A, K_R, R0, obstacles)
            - potentials.total_potential(minus, goals, K_A, K_R, R0, obstacles)
        ) / (2 * h)
    assert_allclose(grad, numeric, rtol=1e-4, atol=1e-4)


def test_repulsion_pushes_two_drones_apart_along_their_axis() -> None:
    positions = np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0]])
    push = potentials.repulsion(2, potentials.neighbour_pairs(positions, R0), K_R, R0)
    expected = (K_R / R0) * (1 - 0.3 / R0)
    assert_allclose(push, [[-expected, 0, 0], [expected, 0, 0]])


def test_sparse_repulsion_equals_all_pairs() -> None:
    rng = np.random.default_rng(1)
    positions = rng.uniform(-1, 1, (80, 3))
    obstacles = rng.uniform(-1, 1, (10, 3))
    sparse = potentials.repulsion(80, potentials.neighbour_pairs(positions, R0, obstacles), K_R, R0)
    assert_allclose(sparse, potentials.dense_repulsion(positions, K_R, R0, obstacles), atol=1e-12)
