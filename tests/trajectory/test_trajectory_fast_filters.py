"""The fast smoothers give what the straightforward ones gave, on any sampling.

The smoothing spline against scipy's ``make_smoothing_spline`` (one spline per column, as the
smoother was written before its banded solver); the corner finder against its per-pair loop.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import make_smoothing_spline

from swarmpaint.errors import InputDataError
from swarmpaint.trajectory import filters

TOLERANCE_PX = 1e-4
"""Largest difference allowed from scipy's solution [px]: far below a pixel (about 3 mm in the
zone), and above the rounding differences of the two solvers at the stiffest penalties."""


def _scipy_spline(values: filters.Array, t_s: filters.Array, cutoff_hz: float) -> filters.Array:
    """The smoother as it was before the banded solver: one scipy spline per column."""
    lam = filters.sample_rate_hz(t_s) / (2.0 * np.pi * cutoff_hz) ** 4
    return np.column_stack([make_smoothing_spline(t_s, col, lam=lam)(t_s) for col in values.T])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(5, 400),
    k=st.integers(1, 3),
    cutoff_hz=st.floats(0.1, 15.0),
    uneven=st.booleans(),
)
def test_spline_matches_scipy_on_random_paths(
    seed: int, n: int, k: int, cutoff_hz: float, uneven: bool
) -> None:
    rng = np.random.default_rng(seed)
    # 30 fps with +-2 ms jitter, or intervals from 2 ms to 0.3 s (dropped frames, lost tracking).
    dt_s = rng.uniform(0.002, 0.3, n - 1) if uneven else 1 / 30 + rng.uniform(-0.002, 0.002, n - 1)
    t_s = np.concatenate([[rng.uniform(0.0, 100.0)], dt_s]).cumsum()
    values = np.cumsum(rng.normal(0.0, 5.0, (n, k)), axis=0) + rng.uniform(0.0, 640.0, k)
    got = filters.spline(values, t_s, cutoff_hz)
    assert got.shape == values.shape
    assert np.max(np.abs(got - _scipy_spline(values, t_s, cutoff_hz))) < TOLERANCE_PX


def test_spline_matches_scipy_on_a_long_noisy_hand_path() -> None:
    # The size the operator screen accepts: 5000 samples of a noisy circle at 30 fps.
    rng = np.random.default_rng(7)
    t_s = np.arange(5000) / 30.0
    angle = np.linspace(0.0, 4.0 * np.pi, t_s.size)
    values = np.column_stack([320 + 200 * np.cos(angle), 240 + 150 * np.sin(angle)])
    values += rng.normal(0.0, 3.0, values.shape)
    for cutoff_hz in (0.5, filters.DETECT_CUTOFF_HZ, filters.ARC_PARAM_CUTOFF_HZ):
        diff = filters.spline(values, t_s, cutoff_hz) - _scipy_spline(values, t_s, cutoff_hz)
        assert np.max(np.abs(diff)) < TOLERANCE_PX


def test_a_straight_line_is_its_own_smoothing_spline_at_any_penalty() -> None:
    # A straight line has g'' = 0, so no penalty and no sampling can bend it.
    t_s = np.cumsum(np.random.default_rng(3).uniform(0.01, 0.2, 50))
    line = np.column_stack([3.0 * t_s + 1.0, -2.0 * t_s + 400.0])
    for lam in (1e-8, 1.0, 1e6):
        assert np.max(np.abs(filters.smoothing_spline_values(line, t_s, lam) - line)) < 1e-6


def _corners_pairwise(points: filters.Array, t_s: filters.Array, min_turn_rad: float) -> list[int]:
    """:func:`filters.find_corners` as it was: each candidate checked against every corner."""
    smoothed = filters.spline(points[:, :2], t_s, filters.DETECT_CUTOFF_HZ)
    reach = filters.corner_reach_px(points)
    turn = filters.turn_angles_rad(smoothed, reach)
    s = filters.arc_length(smoothed)
    corners: list[int] = []
    for i in np.argsort(-turn):
        if turn[i] <= min_turn_rad:
            break
        if all(abs(s[i] - s[c]) > 2.0 * reach for c in corners):
            corners.append(int(i))
    return sorted(corners)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(5, 600),
    noise_px=st.floats(0.0, 30.0),
    min_turn_deg=st.floats(10.0, 120.0),
)
def test_corners_match_the_pairwise_search(
    seed: int, n: int, noise_px: float, min_turn_deg: float
) -> None:
    # A random polygon walk with noise: many corners, and many candidates near each.
    rng = np.random.default_rng(seed)
    t_s = np.arange(n) / 30.0
    heading = np.repeat(rng.uniform(0.0, 2.0 * np.pi, n // 20 + 1), 20)[:n]
    steps = 4.0 * np.column_stack([np.cos(heading), np.sin(heading)])
    points = 320.0 + np.cumsum(steps, axis=0) + rng.normal(0.0, noise_px, (n, 2))
    min_turn_rad = np.deg2rad(min_turn_deg)
    got = filters.find_corners(points, t_s, min_turn_rad).tolist()
    assert got == _corners_pairwise(points, t_s, min_turn_rad)


def test_corner_smoother_on_a_long_path_matches_the_pairwise_search() -> None:
    rng = np.random.default_rng(11)
    n = 5000
    t_s = np.arange(n) / 30.0
    heading = np.repeat(rng.uniform(0.0, 2.0 * np.pi, n // 60 + 1), 60)[:n]
    points = 2000.0 + np.cumsum(3.0 * np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)
    points += rng.normal(0.0, 2.0, points.shape)
    got = filters.find_corners(points, t_s, np.deg2rad(70.0)).tolist()
    assert len(got) > 10
    assert got == _corners_pairwise(points, t_s, np.deg2rad(70.0))


def test_savgol_refuses_a_grid_a_long_gap_would_make_and_smooths_a_short_path() -> None:
    """Samples 1 ms apart, then one 10^5 s later: the grid at the median rate would hold 10^8
    points (2.4 GB). It is refused, naming the gap; the same samples without the gap smooth."""
    t_s = np.array([0.0, 0.001, 0.002, 0.003, 1e5])
    values = np.array([[100.0, 100], [110, 110], [120, 120], [130, 110], [300, 300]])
    with pytest.raises(InputDataError, match=r"longest gap: 1e\+05 s after t = 0.003 s"):
        filters.savgol(values, t_s, 2.0)
    out = filters.savgol(values[:4], t_s[:4], 2.0)
    assert out.shape == (4, 2)
    assert np.isfinite(out).all()
