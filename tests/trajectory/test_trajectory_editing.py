"""DrawnPath: strokes, pen up/down, eraser, clear, joined arrays."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.config import Config, ScreenConfig
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.editing import DrawnPath
from swarmpaint.trajectory.processing import process_path


def _draw_line(path: DrawnPath, xs: np.ndarray, y: float, t0: float) -> float:
    for i, x in enumerate(xs):
        path.append(float(x), y, t0 + 0.1 * i)
    return t0 + 0.1 * len(xs)


def test_pen_up_and_down_make_separate_strokes_and_pen_up_ignores_points() -> None:
    path = DrawnPath()
    assert path.is_empty
    path.append(1.0, 1.0, 0.0)
    assert path.is_empty
    path.pen_down()
    t = _draw_line(path, np.arange(5.0), 10.0, 0.0)
    path.pen_up()
    path.append(99.0, 99.0, t)
    path.pen_down()
    _draw_line(path, np.arange(3.0), 20.0, t + 1.0)
    path.pen_up()
    assert [s.shape for s in path.strokes] == [(5, 2), (3, 2)]
    t_s, pts, palm = path.to_arrays()
    assert palm is None
    assert len(path) == 8
    assert t_s.shape == (8,)
    assert_allclose(pts[5:], [[0, 20], [1, 20], [2, 20]])
    assert np.all(np.diff(t_s) > 0)


def test_erase_near_removes_points_in_radius_and_splits_the_stroke() -> None:
    path = DrawnPath()
    path.pen_down()
    _draw_line(path, np.arange(0.0, 100.0, 10.0), 50.0, 0.0)
    path.pen_up()
    removed = path.erase_near(50.0, 50.0, 15.0)
    assert removed == 3
    assert [s[:, 0].tolist() for s in path.strokes] == [[0, 10, 20, 30], [70, 80, 90]]
    assert path.erase_near(500.0, 500.0, 15.0) == 0
    assert path.erase_near(0.0, 50.0, 1000.0) == 7
    assert path.is_empty
    assert path.strokes == []


def test_erase_while_pen_down_starts_a_new_stroke() -> None:
    path = DrawnPath()
    path.pen_down()
    t = _draw_line(path, np.arange(0.0, 50.0, 10.0), 0.0, 0.0)
    path.erase_near(40.0, 0.0, 1.0)
    _draw_line(path, np.arange(100.0, 120.0, 10.0), 0.0, t)
    assert [len(s) for s in path.strokes] == [4, 2]


def test_clear_and_palm_only_when_every_sample_has_one() -> None:
    path = DrawnPath()
    path.pen_down()
    path.append(1.0, 2.0, 0.0, palm_px=100.0)
    path.append(2.0, 2.0, 0.1, palm_px=110.0)
    assert_allclose(path.to_arrays()[2], [100.0, 110.0])
    path.append(3.0, 2.0, 0.2)
    assert path.to_arrays()[2] is None
    path.clear()
    assert path.is_empty
    assert path.is_pen_down
    path.append(5.0, 5.0, 1.0)
    assert len(path) == 1


def test_screen_clips_points_and_bad_samples_are_rejected() -> None:
    path = DrawnPath(ScreenConfig(width_px=640, height_px=480))
    path.pen_down()
    path.append(-5.0, 500.0, 0.0)
    assert_allclose(path.strokes[0], [[0.0, 480.0]])
    with pytest.raises(InputDataError, match="not after the last one"):
        path.append(1.0, 1.0, 0.0)
    with pytest.raises(InputDataError, match="not finite"):
        path.append(float("nan"), 1.0, 1.0)
    t_s, pts, _ = DrawnPath().to_arrays()
    assert t_s.shape == (0,)
    assert pts.shape == (0, 2)


def test_strokes_are_smoothed_apart_so_the_pen_up_hop_stays_straight() -> None:
    path = DrawnPath()
    path.pen_down()
    t = _draw_line(path, np.linspace(100.0, 300.0, 40), 100.0, 0.0)
    path.pen_up()
    path.pen_down()
    _draw_line(path, np.linspace(300.0, 100.0, 40), 300.0, t + 0.5)
    path.pen_up()
    assert path.stroke_starts == [0, 40]
    t_s, pts, _ = path.to_arrays()
    cfg = Config()
    apart = process_path(t_s, pts, None, cfg, method="spline", stroke_starts=path.stroke_starts)
    joined = process_path(t_s, pts, None, cfg, method="spline")
    top_z = cfg.zone.size_z_m * (1 - 100.0 / cfg.screen.height_px)
    first = apart.points_m[apart.points_m[:, 0] < -0.1]
    assert_allclose(first[first[:, 2] > 1.0][:, 2], top_z, atol=1e-6)
    assert np.abs(joined.points_m[:, 2] - top_z)[joined.points_m[:, 2] > 1.2].max() > 0.01
