"""The Verlet neighbour list returns exactly the k-d tree's pairs while reusing its candidates."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial import cKDTree

from swarmpaint.swarm.neighbours import NeighbourList
from swarmpaint.swarm.potentials import Pairs, neighbour_pairs


def _pair_set(pairs: Pairs) -> set[tuple[int, int]]:
    return set(zip(pairs.i.tolist(), pairs.j.tolist(), strict=True))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(2, 150),
    step_m=st.floats(0.0, 0.2),
    skin_m=st.floats(0.01, 0.5),
)
def test_pairs_match_a_fresh_tree_query_every_call(
    seed: int, n: int, step_m: float, skin_m: float
) -> None:
    rng = np.random.default_rng(seed)
    points = rng.uniform(0.0, 3.0, (n, 3))
    neighbours = NeighbourList(skin_m)
    for _ in range(12):
        radius_m = float(rng.uniform(0.2, 1.0))
        got = neighbours.pairs(points, radius_m)
        want = set(map(tuple, cKDTree(points).query_pairs(radius_m, output_type="ndarray")))
        assert _pair_set(got) == want
        order = np.lexsort((got.j, got.i))
        ref = neighbour_pairs(points, radius_m)
        ref_order = np.lexsort((ref.j, ref.i))
        assert_allclose(got.d_m[order], ref.d_m[ref_order], atol=1e-12)
        assert_allclose(got.u[order], ref.u[ref_order], atol=1e-12)
        points = points + rng.uniform(-step_m, step_m, points.shape)


def test_small_moves_reuse_the_candidates_and_large_moves_query_again() -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(0.0, 4.0, (200, 3))
    neighbours = NeighbourList(skin_m=0.2)
    for _ in range(5):
        neighbours.pairs(points, 0.5)
        points = points + 0.01
    assert neighbours.queries == 1
    points[0] += 0.2
    neighbours.pairs(points, 0.5)
    assert neighbours.queries == 2
    neighbours.pairs(points, 0.75)
    assert neighbours.queries == 3
    neighbours.pairs(points[:150], 0.5)
    assert neighbours.queries == 4


def test_obstacles_are_found_on_every_call() -> None:
    points = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    neighbours = NeighbourList()
    assert neighbours.pairs(points, 0.5).i.size == 0
    near = neighbours.pairs(points, 0.5, np.array([[0.3, 0.0, 1.0]]))
    assert _pair_set(near) == {(0, 2)}
    assert_allclose(near.d_m, [0.3])
