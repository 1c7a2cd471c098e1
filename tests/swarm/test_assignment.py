"""Slot assignment: optimal against brute force, a true permutation, blocks for large swarms."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from swarmpaint.errors import InputDataError
from swarmpaint.swarm.assignment import assign_slots, total_squared_travel_m2
from swarmpaint.swarm.formations import Shape, formation_slots


def _points(n: int) -> st.SearchStrategy[np.ndarray]:
    return arrays(np.float64, (n, 3), elements=st.floats(-3.0, 3.0))


@settings(max_examples=80, deadline=None)
@given(data=st.data(), n=st.integers(1, 5))
def test_assignment_matches_brute_force_minimum(data: st.DataObject, n: int) -> None:
    positions = data.draw(_points(n))
    slots = data.draw(_points(n))
    perm = assign_slots(positions, slots)
    assert sorted(perm.tolist()) == list(range(n))
    best = min(
        total_squared_travel_m2(positions, slots, list(p)) for p in itertools.permutations(range(n))
    )
    assert total_squared_travel_m2(positions, slots, perm) == pytest.approx(
        best, rel=1e-9, abs=1e-12
    )


def test_drones_already_in_shuffled_slots_stay_put() -> None:
    slots = formation_slots(Shape.GRID, 16, [0.0, 0.0, 1.0], 0.6)
    order = np.random.default_rng(3).permutation(16)
    perm = assign_slots(slots[order], slots)
    np.testing.assert_array_equal(perm, order)


def test_blocked_assignment_is_a_permutation_close_to_optimal() -> None:
    rng = np.random.default_rng(7)
    positions = rng.uniform(-4, 4, (300, 3))
    slots = formation_slots(Shape.GRID, 300, [0.0, 0.0, 1.0], 0.5)
    exact = assign_slots(positions, slots)
    blocked = assign_slots(positions, slots, exact_limit=40)
    assert sorted(blocked.tolist()) == list(range(300))
    ratio = total_squared_travel_m2(positions, slots, blocked) / total_squared_travel_m2(
        positions, slots, exact
    )
    assert 1.0 <= ratio < 1.25


def test_mismatched_shapes_are_rejected() -> None:
    with pytest.raises(InputDataError, match="same shape"):
        assign_slots(np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(InputDataError, match="non-finite"):
        assign_slots(np.full((2, 3), np.nan), np.zeros((2, 3)))
