"""The compiled pair loops give what the whole-array numpy formulas give (issue 12: they replaced
them in the controller's per-tick work)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.swarm import pair_kernels


def _scene(seed: int, n: int, p: int, spread_m: float):
    """Points ``(n + 2, 3)`` (the last two coincident with the first: zero-length pairs),
    random candidate pairs ``(p,)`` among them, and random per-pair vectors."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-spread_m, spread_m, (n, 3))
    points = np.vstack([points, points[:1], points[:1]])
    i = rng.integers(0, n + 2, p).astype(np.intp)
    j = rng.integers(0, n + 2, p).astype(np.intp)
    i[:2], j[:2] = 0, n  # one coincident pair at least
    return points, i, j, rng.normal(0.0, 1.0, (p, 3))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40), p=st.integers(2, 200))
def test_measure_pairs_keeps_the_close_candidates_with_their_distances_and_directions(seed, n, p):
    points, i, j, _ = _scene(seed, n, p, 2.0)
    radius_m = 1.5
    ki, kj, d, u = pair_kernels.measure_pairs(points, i, j, radius_m)
    offsets = points[j] - points[i]
    length = np.linalg.norm(offsets, axis=1)
    keep = length <= radius_m
    np.testing.assert_array_equal(ki, i[keep])
    np.testing.assert_array_equal(kj, j[keep])
    np.testing.assert_allclose(d, length[keep], rtol=1e-12, atol=1e-15)
    apart = d > pair_kernels.COINCIDENT_M
    np.testing.assert_allclose(u[apart], offsets[keep][apart] / d[apart, None], atol=1e-12)
    np.testing.assert_array_equal(u[~apart], np.tile([1.0, 0.0, 0.0], ((~apart).sum(), 1)))
    assert (~apart).sum() >= 1


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40), p=st.integers(2, 200))
def test_closing_speeds_and_scatter_match_their_numpy_forms(seed, n, p):
    points, i, j, values = _scene(seed, n, p, 2.0)
    velocities = np.random.default_rng(seed + 1).normal(0.0, 1.0, points.shape)
    u = values / np.linalg.norm(values, axis=1, keepdims=True)
    closing = pair_kernels.closing_speeds(velocities, i, j, u)
    np.testing.assert_allclose(closing, np.sum((velocities[i] - velocities[j]) * u, axis=1))
    # Scattered onto the first n points only: indices n and n + 1 stand for obstacle points.
    expected = np.zeros((n, 3))
    for q in range(p):
        if i[q] < n:
            expected[i[q]] += values[q]
        if j[q] < n:
            expected[j[q]] -= values[q]
    np.testing.assert_allclose(pair_kernels.scatter_pairs(n, i, j, values), expected, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), limit=st.floats(0.01, 5.0))
def test_limit_norms_shortens_only_what_is_too_long_and_keeps_directions(seed, limit):
    vectors = np.random.default_rng(seed).normal(0.0, 2.0, (50, 3))
    vectors[0] = 0.0
    out = pair_kernels.limit_norms(vectors, limit)
    before, after = np.linalg.norm(vectors, axis=1), np.linalg.norm(out, axis=1)
    np.testing.assert_allclose(after, np.minimum(before, limit), rtol=1e-12, atol=1e-15)
    short = before <= limit
    np.testing.assert_array_equal(out[short], vectors[short])
    long = ~short
    np.testing.assert_allclose(out[long] * (before[long] / limit)[:, None], vectors[long])
