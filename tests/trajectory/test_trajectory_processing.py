"""Trajectory pipeline math: alpha-beta numbers, smoothers, resampling, Eq. 1, geofence, timing."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from swarmpaint.config import Config, ScreenConfig, TrajectoryConfig, ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory import filters
from swarmpaint.trajectory.processing import (
    METHODS,
    RECOMMENDED_METHOD,
    arc_length,
    geofence_box,
    process_path,
    resample_uniform,
    screen_to_world,
    smooth,
    world_to_screen,
)

CFG = Config()
seeds = st.integers(0, 2**32 - 1)


def test_alpha_beta_step_response_matches_hand_computation() -> None:
    # alpha = 0.7, beta = 0.49 / 1.3; x0 = 0, v0 = 0, dt = 1 s, input steps from 0 to 1.
    out = filters.alpha_beta(np.array([[0.0], [1.0], [1.0], [1.0]]), np.arange(4.0), 0.7)
    assert_allclose(out[:, 0], [0.0, 0.7, 1.0230769, 1.1113018], atol=1e-6)


def test_benedict_bordner_beta_of_the_paper_alpha() -> None:
    assert filters.benedict_bordner_beta(0.7) == pytest.approx(0.49 / 1.3)


def test_alpha_beta_uses_each_sample_interval() -> None:
    # A constant-velocity target sampled with a dropped frame: after settling, no error at all.
    t = np.concatenate([np.arange(40.0), [41.0, 42.0, 43.0]]) / 30.0
    z = np.column_stack([100.0 * t, -50.0 * t])
    out = filters.alpha_beta(z, t, 0.7)
    assert_allclose(out[-4:], z[-4:], atol=1e-6)


def test_alpha_beta_lag_and_spline_gain_on_a_circle() -> None:
    # Constant acceleration a gives the steady-state error a T^2 (1 - alpha) / beta (Kalata 1984).
    t = np.arange(300) / 30.0
    radius_px, w_rad_s = 100.0, 1.0
    z = radius_px * np.column_stack([np.cos(w_rad_s * t), np.sin(w_rad_s * t)])
    err = np.linalg.norm(filters.alpha_beta(z, t, 0.7) - z, axis=1)[100:]
    expected = radius_px * w_rad_s**2 * (1 / 30.0) ** 2 * 0.3 / filters.benedict_bordner_beta(0.7)
    assert_allclose(err, expected, rtol=0.02)
    # The smoothing spline's gain is 1 / (1 + (f / f_c)^4): a circle at 1/(2 pi) Hz shrinks by 1 %.
    radius = np.linalg.norm(filters.spline(z, t, 0.5), axis=1)[100:-100]
    assert_allclose(radius, radius_px / (1 + (w_rad_s / (2 * np.pi) / 0.5) ** 4), rtol=2e-3)


def test_spline_and_savgol_keep_a_straight_constant_speed_line() -> None:
    t = np.arange(90) / 30.0
    z = np.column_stack([10.0 + 80.0 * t, 200.0 - 30.0 * t])
    assert_allclose(filters.spline(z, t, 0.5), z, atol=1e-6)
    assert_allclose(filters.savgol(z, t, 0.5), z, atol=1e-6)
    assert_allclose(filters.one_euro(np.full((30, 2), 7.0), t[:30], 0.2, 0.01), 7.0)


def test_corner_smoother_keeps_the_corners_of_a_clean_square() -> None:
    side = np.linspace(0.0, 1.0, 60, endpoint=False)
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float)
    pts = np.concatenate([a + side[:, None] * (b - a) for a, b in itertools.pairwise(corners)])
    pts = 100.0 + 200.0 * np.vstack([pts, corners[-1:]])
    t = np.arange(len(pts)) / 30.0
    found = filters.find_corners(pts, t, np.deg2rad(70.0))
    assert_allclose(found, [60, 120, 180])
    out = filters.corner(pts, t, 0.5, np.deg2rad(70.0))
    assert_allclose(out[found], pts[found], atol=1.0)
    rounded = filters.spline(pts, t, 0.5)
    assert np.linalg.norm(rounded[found] - pts[found], axis=1).min() > 5.0


@given(seeds, st.integers(2, 30), st.integers(2, 3), st.floats(0.5, 20.0))
def test_resample_keeps_endpoints_and_equal_steps(
    seed: int, n: int, k: int, spacing: float
) -> None:
    pts = np.random.default_rng(seed).uniform(0.0, 100.0, (n, k))
    out = resample_uniform(pts, spacing)
    total = arc_length(pts)[-1]
    steps = max(1, round(total / spacing))
    step = total / steps
    assert out.shape == (steps + 1, k)
    assert_allclose(out[0], pts[0])
    assert_allclose(out[-1], pts[-1], atol=1e-9)
    assert np.all(np.linalg.norm(np.diff(out, axis=0), axis=1) <= step + 1e-9)
    assert abs(step - spacing) <= spacing / 2 or steps == 1


@given(seeds, st.integers(2, 40), st.floats(0.01, 5.0))
def test_resample_on_a_line_is_exactly_equally_spaced(seed: int, n: int, spacing: float) -> None:
    rng = np.random.default_rng(seed)
    s = np.sort(np.concatenate([[0.0, 10.0], rng.uniform(0.0, 10.0, n)]))
    pts = np.array([1.0, 2.0, -3.0]) + s[:, None] * np.array([0.6, 0.0, 0.8])
    out = resample_uniform(pts, spacing)
    gaps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert_allclose(gaps, gaps[0], rtol=1e-9)
    assert_allclose(out[[0, -1]], pts[[0, -1]], atol=1e-12)


def test_resample_rejects_bad_spacing_and_handles_zero_length() -> None:
    with pytest.raises(InputDataError, match="spacing"):
        resample_uniform(np.zeros((3, 2)), 0.0)
    assert resample_uniform(np.ones((4, 3)), 0.1).shape == (1, 3)


@given(seeds, st.integers(1, 50), st.booleans())
def test_eq1_round_trip(seed: int, n: int, with_palm: bool) -> None:
    rng = np.random.default_rng(seed)
    screen = ScreenConfig(
        width_px=int(rng.integers(100, 2000)), height_px=int(rng.integers(100, 2000))
    )
    zone = ZoneConfig(
        size_x_m=rng.uniform(1, 10), size_y_m=rng.uniform(1, 10), size_z_m=rng.uniform(1, 10)
    )
    px = rng.uniform(0, 1, (n, 2)) * [screen.width_px, screen.height_px]
    palm = rng.uniform(screen.palm_min_px, screen.palm_max_px, n) if with_palm else None
    world = screen_to_world(px, palm, screen, zone)
    back_px, back_palm = world_to_screen(world, screen, zone)
    assert_allclose(back_px, px, atol=1e-9)
    if palm is not None:
        assert_allclose(back_palm, palm, atol=1e-9)
    else:
        assert_allclose(world[:, 1], 0.0)


def test_eq1_has_up_as_up_and_centres_x() -> None:
    px = np.array([[0.0, 0.0], [320.0, 480.0], [640.0, 240.0]])
    world = screen_to_world(px, np.array([200.0, 100.0, 200.0]), CFG.screen, CFG.zone)
    assert_allclose(world, [[-1.0, 1.0, 2.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])


@settings(max_examples=40, deadline=None)
@given(seeds, st.integers(2, 80), st.sampled_from(METHODS), st.booleans())
def test_processed_paths_are_inside_the_geofence_equally_spaced_and_timed(
    seed: int, n: int, method: str, with_palm: bool
) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.1, n))
    px = rng.uniform(0, 1, (n, 2)) * [CFG.screen.width_px, CFG.screen.height_px]
    palm = rng.uniform(20.0, 250.0, n) if with_palm else None
    path = process_path(t, px, palm, CFG, method=method)
    lo, hi = geofence_box(CFG.zone)
    assert np.all(path.points_m >= lo - 1e-12)
    assert np.all(path.points_m <= hi + 1e-12)
    gaps = np.linalg.norm(np.diff(path.points_m, axis=0), axis=1)
    assert gaps.max() <= 1.5 * CFG.trajectory.spacing_m
    assert path.t_s[0] == 0.0
    assert_allclose(np.diff(path.t_s) * CFG.trajectory.speed_mps, gaps, rtol=1e-9, atol=1e-12)


def test_process_path_maps_a_drawn_line_to_metres_at_the_flight_speed() -> None:
    t = np.linspace(0.0, 2.0, 61)
    px = np.column_stack([np.linspace(160.0, 480.0, 61), np.full(61, 240.0)])
    path = process_path(t, px, None, CFG, method="paper")
    assert_allclose(path.points_m[[0, -1]], [[-0.5, 0.0, 1.0], [0.5, 0.0, 1.0]], atol=1e-2)
    assert len(path.t_s) == 21
    assert path.duration_s == pytest.approx(
        np.linalg.norm(path.points_m[-1] - path.points_m[0]) / 0.3
    )


def test_process_path_clamps_the_screen_edge_into_the_geofence_less_the_braking_inset() -> None:
    px = np.array([[0.0, 0.0], [640.0, 0.0], [640.0, 480.0]])
    path = process_path([0.0, 1.0, 2.0], px, None, CFG, method="none")
    inset = 0.3**2 / (2 * CFG.swarm.max_accel_mps2) + CFG.swarm.goal_margin_m
    assert_allclose(path.points_m[0], [-0.9 + inset, 0.0, 1.9 - inset])
    assert_allclose(path.points_m[-1], [0.9 - inset, 0.0, 0.1 + inset])


@pytest.mark.parametrize(
    ("t", "px", "message"),
    [
        ([0.0], [[1.0, 1.0]], "at least 2 points"),
        ([0.0, 1.0], [[1.0, np.nan], [2.0, 2.0]], "point 0: y_px is not a finite"),
        (
            [0.0, 1.0, 1.0],
            [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]],
            "point 2: t_s = 1.0 does not increase",
        ),
        ([0.0, 1.0], [[1.0, 1.0], [700.0, 2.0]], "point 1: point .* off the 640 x 480 px screen"),
    ],
)
def test_process_path_rejects_bad_input(
    t: list[float], px: list[list[float]], message: str
) -> None:
    with pytest.raises(InputDataError, match=message):
        process_path(t, px, None, CFG)


def test_unknown_method_is_named() -> None:
    with pytest.raises(InputDataError, match=r"unknown smoothing method 'kalman'.*paper"):
        smooth(np.zeros((3, 2)), np.arange(3.0), "kalman", TrajectoryConfig())


def test_methods_match_the_config_choices_and_recommended_is_one() -> None:
    import dataclasses

    field = {f.name: f for f in dataclasses.fields(TrajectoryConfig)}["method"]
    assert set(field.metadata["choices"]) == set(METHODS)
    assert RECOMMENDED_METHOD in METHODS
