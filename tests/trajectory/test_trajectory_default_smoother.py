"""The default smoothers (trajectory.method, trajectory.mouse_method) over drawing speeds.

They must keep the drawn ends (no lag), stay inside the drawn extent on fast corners (no ringing),
give nearly the same path for a shape however fast it is drawn, and beat the paper's pipeline on
every shape of the tracing benchmark for hand, fast-hand and mouse input.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from swarmpaint.config import Config
from swarmpaint.experiments.bench_tracing import run_shape
from swarmpaint.experiments.tracing_model import INPUT_MODELS, TraceShape
from swarmpaint.trajectory.processing import arc_length, process_path, screen_to_world

CFG = Config()
DEFAULTS = sorted({CFG.trajectory.method, CFG.trajectory.mouse_method})
FPS_HZ = 30.0
M_PER_PX_Z = CFG.zone.size_z_m / CFG.screen.height_px

SHAPES_PX = {
    "square": [[200, 120], [440, 120], [440, 360], [200, 360], [200, 120]],
    "open_square": [[200, 120], [440, 120], [440, 360], [200, 360]],
    "triangle": [[320, 100], [480, 380], [160, 380], [320, 100]],
    "zigzag": [[100, 300], [250, 150], [400, 300], [550, 150]],
    "line": [[160, 240], [480, 240]],
}


def _drawn(
    corners_px: list[list[int]], duration_s: float, jitter_px: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Samples at 30 fps along the polyline at constant speed, with white jitter."""
    poly = np.asarray(corners_px, dtype=np.float64)
    s_poly = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    t = np.arange(int(duration_s * FPS_HZ) + 1) / FPS_HZ
    s = s_poly[-1] * t / t[-1]
    pts = np.column_stack([np.interp(s, s_poly, poly[:, k]) for k in range(2)])
    pts += np.random.default_rng(seed).normal(0.0, jitter_px, pts.shape)
    return t, np.clip(pts, 0.0, [CFG.screen.width_px, CFG.screen.height_px])


def _dense(points_m: np.ndarray, step_m: float = 0.001) -> np.ndarray:
    s = arc_length(points_m)
    grid = np.linspace(0.0, s[-1], int(np.ceil(s[-1] / step_m)) + 1)
    return np.column_stack([np.interp(grid, s, points_m[:, k]) for k in range(3)])


def _world(points_px: np.ndarray) -> np.ndarray:
    return screen_to_world(points_px, None, CFG.screen, CFG.zone)


shapes = st.sampled_from(sorted(SHAPES_PX))
durations = st.floats(1.5, 20.0)
jitters = st.floats(0.0, 2.0)
seeds = st.integers(0, 2**31)


@pytest.mark.parametrize("method", DEFAULTS)
@settings(max_examples=25, deadline=None)
@given(name=shapes, duration_s=durations, jitter_px=jitters, seed=seeds)
def test_default_keeps_the_drawn_ends_at_any_speed(
    method: str, name: str, duration_s: float, jitter_px: float, seed: int
) -> None:
    t, pts = _drawn(SHAPES_PX[name], duration_s, jitter_px, seed)
    path = process_path(t, pts, None, CFG, method=method)
    ends = _world(np.asarray(SHAPES_PX[name], dtype=np.float64)[[0, -1]])
    # An end is one noisy sample: allow 1 cm plus 3.5 standard deviations of its jitter in metres
    # (the coarser axis, z); a lagging smoother misses by the distance drawn during its lag.
    tolerance_m = 0.01 + 3.5 * jitter_px * M_PER_PX_Z
    assert np.linalg.norm(path.points_m[0] - ends[0]) < tolerance_m
    assert np.linalg.norm(path.points_m[-1] - ends[1]) < tolerance_m


@pytest.mark.parametrize("method", DEFAULTS)
@settings(max_examples=25, deadline=None)
@given(name=shapes, duration_s=st.floats(2.0, 8.0), jitter_px=jitters, seed=seeds)
def test_default_does_not_overshoot_the_drawn_extent_when_drawn_fast(
    method: str, name: str, duration_s: float, jitter_px: float, seed: int
) -> None:
    t, pts = _drawn(SHAPES_PX[name], duration_s, jitter_px, seed)
    path = process_path(t, pts, None, CFG, method=method)
    drawn = _world(pts)
    assert np.all(path.points_m >= drawn.min(axis=0) - 0.02)
    assert np.all(path.points_m <= drawn.max(axis=0) + 0.02)


@pytest.mark.parametrize("method", DEFAULTS)
@settings(max_examples=20, deadline=None)
@given(name=shapes, slow_s=st.floats(8.0, 20.0), fast_s=st.floats(3.0, 5.0))
def test_default_path_barely_depends_on_drawing_speed(
    method: str, name: str, slow_s: float, fast_s: float
) -> None:
    slow = process_path(*_drawn(SHAPES_PX[name], slow_s, 0.0, 0), None, CFG, method=method)
    fast = process_path(*_drawn(SHAPES_PX[name], fast_s, 0.0, 0), None, CFG, method=method)
    # Hausdorff distance between the two flown polylines (densified to 1 mm, so the 5 cm point
    # spacing, which falls differently on paths of slightly different length, does not count).
    a, b = _dense(slow.points_m), _dense(fast.points_m)
    assert max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()) < 0.02


@pytest.mark.parametrize("shape", list(TraceShape))
@pytest.mark.parametrize("input_name", sorted(INPUT_MODELS))
def test_default_beats_the_paper_on_every_shape_and_input(
    shape: TraceShape, input_name: str
) -> None:
    method = CFG.trajectory.mouse_method if input_name == "mouse" else CFG.trajectory.method
    result = run_shape(
        shape, CFG, seed=0, trials=10, fly=0, ours=method, model=INPUT_MODELS[input_name]
    )
    assert result["ours"]["mean_m"] < result["paper"]["mean_m"]
    assert result["ours"]["max_m"] < result["paper"]["max_m"]
