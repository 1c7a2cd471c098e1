"""Slot assignment: optimal against brute force, a true permutation, blocks for large swarms, and
CAPT's guarantee for synchronized straight lines (closest approach exact, checked by sampling)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.distance import pdist

from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.swarm import assignment
from swarmpaint.swarm.assignment import (
    _pairs_of,
    assign_slots,
    capt_separation_m,
    is_exact,
    synchronized_clearance_m,
    total_squared_travel_m2,
    untangle,
)
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.vehicles.layout import floor_grid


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


def _separated(candidates: np.ndarray, gap_m: float) -> np.ndarray:
    """The candidates kept in order when at least ``gap_m`` from every one kept before."""
    kept: list[np.ndarray] = []
    for point in candidates:
        if all(np.linalg.norm(point - other) >= gap_m for other in kept):
            kept.append(point)
    return np.array(kept).reshape(-1, 3)


@settings(max_examples=60, deadline=None)
@given(
    starts=arrays(np.float64, (24, 3), elements=st.floats(-2.0, 2.0)),
    goals=arrays(np.float64, (24, 3), elements=st.floats(-2.0, 2.0)),
    distance_m=st.floats(0.2, 0.8),
    shift=st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-1, 1)),
)
def test_capt_separated_starts_and_goals_stay_apart_on_synchronized_lines(
    starts: np.ndarray, goals: np.ndarray, distance_m: float, shift: tuple[float, float, float]
) -> None:
    """CAPT: optimal assignment + synchronized straight lines + endpoints sqrt(2) d apart => d."""
    gap_m = capt_separation_m(distance_m)
    a = _separated(starts, gap_m)
    b = _separated(goals, gap_m) + np.array(shift)
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    perm = assign_slots(a, b)
    assert synchronized_clearance_m(a, b[perm], 10.0) >= distance_m - 1e-9
    # the pair condition behind it: no start offset points against its goal offset
    dx = a[:, None, :] - a[None, :, :]
    dg = b[perm][:, None, :] - b[perm][None, :, :]
    assert np.einsum("ijk,ijk->ij", dx, dg).min() >= -1e-9


@settings(max_examples=40, deadline=None)
@given(data=st.data(), n=st.integers(2, 7))
def test_closest_approach_matches_dense_sampling_in_time(data: st.DataObject, n: int) -> None:
    starts, goals = data.draw(_points(n)), data.draw(_points(n))
    exact = synchronized_clearance_m(starts, goals, 100.0)
    s = np.linspace(0.0, 1.0, 2001)[:, None, None]
    path = starts[None] + s * (goals - starts)[None]
    sampled = min(float(pdist(p).min()) for p in path)
    assert exact <= sampled + 1e-9
    assert exact == pytest.approx(sampled, abs=5e-3)


def test_a_head_on_swap_is_reported_and_the_optimal_assignment_avoids_it() -> None:
    starts = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    swapped = starts[::-1]
    assert synchronized_clearance_m(starts, swapped, 1.0) == pytest.approx(0.0)
    assert synchronized_clearance_m(starts, swapped[assign_slots(starts, swapped)], 1.0) == 1.0


def test_the_sliced_pair_search_finds_what_checking_every_pair_finds(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(11)
    starts = formation_slots(Shape.GRID, 80, [0.0, 0.0, 0.0], 0.5)
    goals = formation_slots(Shape.CIRCLE, 80, [1.0, 2.0, 2.0], 0.5)[rng.permutation(80)]
    every = synchronized_clearance_m(starts, goals, 0.35)
    monkeypatch.setattr(assignment, "DENSE_PAIRS_LIMIT", 1)
    assert synchronized_clearance_m(starts, goals, 0.35) == every
    assert every < 0.35  # a random assignment crosses paths
    monkeypatch.setattr(assignment, "DENSE_PAIRS_LIMIT", 512)
    best = goals[assign_slots(starts, goals)]
    assert synchronized_clearance_m(starts, best, 0.35) == 0.35


def _gap(positions: np.ndarray, slots: np.ndarray, **options: int) -> float:
    ours = total_squared_travel_m2(positions, slots, assign_slots(positions, slots, **options))
    best = total_squared_travel_m2(positions, slots, assign_slots(positions, slots))
    return ours / best - 1.0


@pytest.mark.parametrize(
    ("shape", "centre", "spacing_m", "most"),
    [(Shape.CIRCLE, [3.0, 1.0, 3.0], 0.6, 0.01), (Shape.GRID, [1.0, 2.0, 2.0], 0.8, 0.02)],
)
def test_blocks_with_regrouping_stay_near_the_optimum_from_the_floor_grid(
    shape: Shape, centre: list[float], spacing_m: float, most: float
) -> None:
    floor = formation_slots(Shape.GRID, 700, [0.0, 0.0, 0.0], 0.5)
    floor += np.random.default_rng(2).normal(0.0, 0.02, floor.shape)
    slots = formation_slots(shape, 700, centre, spacing_m)
    assert 0.0 <= _gap(floor, slots, exact_limit=100) < most


def test_regrouping_passes_never_raise_the_total() -> None:
    rng = np.random.default_rng(5)
    positions = formation_slots(Shape.GRID, 500, [0.0, 0.0, 2.0], 0.6)
    slots = formation_slots(Shape.GRID, 500, [0.5, 0.0, 2.5], 0.78, 0.52)[rng.permutation(500)]
    gaps = [_gap(positions, slots, exact_limit=50, refine_passes=k) for k in (0, 1, 3)]
    assert gaps[0] >= gaps[1] >= gaps[2] >= 0.0
    assert gaps[0] > gaps[2]


def test_bad_options_are_rejected() -> None:
    with pytest.raises(InputDataError, match="refine_passes"):
        assign_slots(np.zeros((2, 3)), np.ones((2, 3)), refine_passes=-1)
    with pytest.raises(InputDataError, match="within_m"):
        synchronized_clearance_m(np.zeros((2, 3)), np.ones((2, 3)), 0.0)
    assert synchronized_clearance_m(np.zeros((1, 3)), np.ones((1, 3)), 1.0) == math.inf
    assert is_exact(1000)
    assert not is_exact(1001)


def test_a_turned_and_spread_grid_stays_near_the_optimum(monkeypatch: pytest.MonkeyPatch) -> None:
    grid = formation_slots(Shape.GRID, 700, [0.0, 0.0, 2.0], 0.6)
    turned = formation_slots(Shape.GRID, 700, [0.5, 0.0, 2.5], 0.78, 0.52)
    assert 0.0 <= _gap(grid, turned, exact_limit=100) < 0.02
    # it is the coarse candidate that follows the turn: the blocks alone are far off
    monkeypatch.setattr(assignment, "GROUP_MAX", 0)
    assert _gap(grid, turned, exact_limit=100) > 0.05


_ZONE = Config().replace("zone", size_x_m=40.0, size_y_m=40.0).zone


@settings(deadline=None, max_examples=15)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 60))
def test_untangled_goals_never_point_apart_for_pairs_that_come_near(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    starts = floor_grid(n, _ZONE, 0.6) + np.array([0.0, 0.0, 2.0])
    goals = starts[rng.permutation(n)] + rng.normal(0, 0.5, (1, 3))
    perm = untangle(starts, goals, 1.0)
    assert sorted(perm) == list(range(n))
    untangled = goals[perm]
    travel = lambda g: float(((g - starts) ** 2).sum())  # noqa: E731
    assert travel(untangled) <= travel(goals) + 1e-9
    assert synchronized_clearance_m(starts, untangled, 0.35) >= 0.35 - 1e-9


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 80), share=st.floats(0.0, 1.0))
def test_untangle_tests_every_near_pair_of_a_drone_it_moved(
    seed: int, n: int, share: float
) -> None:
    rng = np.random.default_rng(seed)
    points = rng.uniform(0.0, 5.0, (n, 3))
    which = rng.random(n) < share
    found = {tuple(sorted(p)) for p in _pairs_of(points, which, 1.5).tolist()}
    close = np.linalg.norm(points[:, None] - points[None], axis=2) <= 1.5
    expected = {
        (a, b) for a, b in zip(*np.nonzero(np.triu(close, 1)), strict=True) if which[a] or which[b]
    }
    assert found == expected


def test_no_pair_that_comes_near_is_left_crossed_in_a_large_swarm() -> None:
    """1500 drones to a turned, grown grid, assigned in blocks: the first round re-tests every
    pair, the next only the few dozen drones whose goals it swapped (at the blocks' borders)."""
    n, within_m = 1500, 1.0
    starts = floor_grid(n, _ZONE, 0.6) + np.array([0.0, 0.0, 2.0])
    turn = np.array([[np.cos(0.7), -np.sin(0.7), 0.0], [np.sin(0.7), np.cos(0.7), 0.0], [0, 0, 1]])
    goals = (starts - starts.mean(axis=0)) @ turn.T * 1.3 + starts.mean(axis=0) + [3.0, -2.0, 1.0]
    goals = goals[assign_slots(starts, goals)]
    untangled = goals[untangle(starts, goals, within_m)]
    i, j = np.triu_indices(n, k=1)
    offset, change = starts[i] - starts[j], untangled[i] - untangled[j] - (starts[i] - starts[j])
    change_sq = np.maximum(np.einsum("kd,kd->k", change, change), 1e-300)  # 0: parallel moves
    s = np.clip(-np.einsum("kd,kd->k", offset, change) / change_sq, 0.0, 1.0)
    near = np.linalg.norm(offset + s[:, None] * change, axis=1) < within_m
    apart = np.einsum("kd,kd->k", offset, untangled[i] - untangled[j]) < -1e-12
    assert near.sum() > 1000
    assert not (near & apart).any()
