"""A drawn path never holds more than :data:`MAX_PATH_POINTS` samples: longer drawings are thinned."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.config import Config
from swarmpaint.trajectory.editing import DrawnPath
from swarmpaint.trajectory.processing import process_path
from swarmpaint.trajectory.types import MAX_PATH_POINTS
from swarmpaint.ui import protocol

CFG = Config()
FPS_HZ = 30.0


def _spiral_px(n: int) -> np.ndarray:
    """``n`` samples of a three-turn spiral across the 640 x 480 screen, one per frame."""
    k = np.arange(n)
    angle = 6.0 * np.pi * k / max(n - 1, 1)
    radius = 20.0 + 180.0 * k / max(n - 1, 1)
    return np.column_stack([320.0 + radius * np.cos(angle), 240.0 + radius * np.sin(angle)])


def _draw(path: DrawnPath, points_px: np.ndarray, t0_s: float = 0.0) -> None:
    path.pen_down()
    for i, (x, y) in enumerate(points_px):
        path.append(float(x), float(y), t0_s + i / FPS_HZ)
    path.pen_up()


def test_the_operator_screen_caps_mouse_paths_at_the_same_number() -> None:
    assert protocol.MAX_PATH_POINTS == MAX_PATH_POINTS == 5000


def test_a_50000_sample_stroke_stays_under_the_cap_and_spans_start_to_end() -> None:
    drawn = _spiral_px(50_000)
    path = DrawnPath()
    _draw(path, drawn)
    t_s, points_px, _ = path.to_arrays()
    assert 2 <= len(path) <= MAX_PATH_POINTS
    assert len(path) > MAX_PATH_POINTS // 2  # thinned only as much as needed
    np.testing.assert_array_equal(points_px[0], drawn[0])
    np.testing.assert_array_equal(points_px[-1], drawn[-1])
    assert t_s[0] == 0.0
    assert t_s[-1] == (len(drawn) - 1) / FPS_HZ
    # Thinned evenly: every kept interval is one stride (the last, up to the stroke's end, shorter).
    gaps = np.round(np.diff(t_s) * FPS_HZ).astype(int)
    assert np.all(gaps[:-1] == gaps[0])
    assert 1 <= gaps[-1] <= gaps[0]


def test_a_thinned_drawing_flies_the_same_path_as_the_whole_drawing() -> None:
    rng = np.random.default_rng(5)
    drawn = _spiral_px(20_000) + rng.normal(0.0, 1.5, (20_000, 2))
    path = DrawnPath()
    _draw(path, drawn)
    assert len(path) <= MAX_PATH_POINTS
    t_s, points_px, _ = path.to_arrays()
    thinned = process_path(t_s, points_px, None, CFG).points_m
    whole_t = np.arange(len(drawn)) / FPS_HZ
    whole = process_path(whole_t, drawn, None, CFG).points_m
    # Hausdorff distance between the two flown paths: a fraction of the drones' 5 cm point spacing.
    d = np.linalg.norm(thinned[:, None, :] - whole[None, :, :], axis=2)
    assert max(d.min(axis=1).max(), d.min(axis=0).max()) < 0.01


def test_every_stroke_keeps_its_start_and_end_when_thinned() -> None:
    path = DrawnPath()
    strokes = [_spiral_px(12_000) + 0.0, _spiral_px(9_000)[::-1].copy()]
    t0_s = 0.0
    for stroke in strokes:
        _draw(path, stroke, t0_s)
        t0_s += len(stroke) / FPS_HZ + 1.0
    assert len(path) <= MAX_PATH_POINTS
    kept = path.strokes
    assert len(kept) == 2
    for got, drawn in zip(kept, strokes, strict=True):
        np.testing.assert_array_equal(got[0], drawn[0])
        np.testing.assert_array_equal(got[-1], drawn[-1])
    assert path.stroke_starts == [0, len(kept[0])]


def test_a_path_under_the_cap_is_kept_whole() -> None:
    drawn = _spiral_px(MAX_PATH_POINTS)
    path = DrawnPath()
    _draw(path, drawn)
    np.testing.assert_array_equal(path.to_arrays()[1], drawn)


@settings(max_examples=40, deadline=None)
@given(
    max_points=st.integers(4, 40),
    stroke_lengths=st.lists(st.integers(1, 200), min_size=1, max_size=30),
)
def test_any_drawing_stays_under_any_cap(max_points: int, stroke_lengths: list[int]) -> None:
    # Many short strokes cannot all be thinned (each keeps its ends): then samples are refused.
    path = DrawnPath(max_points=max_points)
    t0_s = 0.0
    for n in stroke_lengths:
        _draw(path, _spiral_px(n), t0_s)
        t0_s += n / FPS_HZ + 1.0
        assert len(path) <= max_points
    t_s, _, _ = path.to_arrays()
    assert np.all(np.diff(t_s) > 0)
    assert t_s[0] == 0.0
