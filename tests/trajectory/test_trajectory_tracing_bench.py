"""The tracing benchmark's hand model and scoring, and that our smoother beats the paper's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.app.cli import main
from swarmpaint.config import Config
from swarmpaint.experiments import template_recogniser
from swarmpaint.experiments.bench_tracing import fly_path, longest_trace, run_shape
from swarmpaint.experiments.tracing_model import (
    MOUSE_MODEL,
    TABLE_I_SHAPES,
    HandModel,
    TraceShape,
    distances_to_polyline,
    draw_time_s,
    free_curve,
    shape_polyline,
    simulate_trace,
)
from swarmpaint.study.scoring import distance_stats
from swarmpaint.trajectory.processing import METHODS, RECOMMENDED_METHOD, process_path
from swarmpaint.trajectory.types import MAX_PATH_POINTS

CFG = Config()


def test_distance_to_polyline_is_exact() -> None:
    square = shape_polyline(TraceShape.SQUARE, 1.0, np.array([0.0, 0.0, 1.0]))
    pts = np.array([[0.0, 0.0, 1.0], [0.7, 0.0, 1.0], [0.6, 0.0, 1.6], [0.5, 0.3, 1.5]])
    assert_allclose(distances_to_polyline(pts, square), [0.5, 0.2, np.hypot(0.1, 0.1), 0.3])
    stats = distance_stats(pts[:2], square)
    assert stats == pytest.approx({"max_m": 0.5, "mean_m": 0.35, "rmse_m": np.sqrt(0.145)})


@pytest.mark.parametrize("shape", list(TraceShape))
def test_hand_model_draws_the_shape_at_30_fps_with_dropped_frames(shape: TraceShape) -> None:
    trace = simulate_trace(shape, CFG, np.random.default_rng(7))
    dt = np.diff(trace.t_s)
    assert np.all(dt > 0)
    assert np.median(dt) == pytest.approx(1 / 30, rel=0.1)
    assert dt.max() > 1.5 / 30
    duration_s = draw_time_s(shape, trace.true_polyline_m, HandModel())
    assert len(trace.t_s) < duration_s * 30
    assert trace.t_s[-1] == pytest.approx(duration_s, abs=0.5 / 30 + 0.002)  # a frame, jitter
    raw = process_path(trace.t_s, trace.points_px, None, CFG, method="none")
    stats = distance_stats(raw.points_m, trace.true_polyline_m)
    assert 0.01 < stats["mean_m"] < 0.1
    assert 0.03 < stats["max_m"] < 0.3


@pytest.mark.parametrize("shape", TABLE_I_SHAPES)
def test_ours_beats_the_paper_pipeline_on_a_fixed_seed(shape: TraceShape) -> None:
    result = run_shape(shape, CFG, seed=0, trials=4, fly=0, ours=RECOMMENDED_METHOD)
    assert result["ours"]["mean_m"] < result["paper"]["mean_m"]
    assert result["ours"]["max_m"] < result["paper"]["max_m"]
    assert result["ours"]["rmse_m"] < result["paper"]["rmse_m"]
    assert result["ratio_ours_paper"]["mean_m"] < 1.0
    # the shape assist beats every smoother, and a grid the pattern lies on beats the assist
    assert result["assisted_grid"]["mean_m"] < result["assisted"]["mean_m"]
    assert result["assisted"]["mean_m"] < result["ours"]["mean_m"]


def test_simulated_drone_flies_the_processed_path() -> None:
    trace = simulate_trace(TraceShape.TRIANGLE, CFG, np.random.default_rng(1))
    path = process_path(trace.t_s, trace.points_px, None, CFG, method=RECOMMENDED_METHOD)
    track = fly_path(path, CFG)
    assert len(track) > 0.9 * path.duration_s * CFG.swarm.control_rate_hz
    assert distances_to_polyline(track, np.column_stack([path.points_m])).max() < 0.1
    assert distance_stats(track, trace.true_polyline_m)["mean_m"] < 0.1


def test_bench_cli_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "tracing", "--json", "--trials", "1", "--fly", "0", "--seed", "3"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["shapes"]) == {"square", "circle", "triangle", "free"}
    assert set(result["confusion"]) == set(result["shapes"])
    assert all(sum(row.values()) == 1 for row in result["confusion"].values())
    assert set(result["assisted_meets_goal"]) == {"assisted", "assisted_grid"}
    assert set(result["assisted_meets_goal"]["assisted_grid"]) == {"square", "circle", "triangle"}
    assert set(result["off_grid"]) == {"square", "circle", "triangle"}
    assert all(o["assisted_grid_m"] > 0.0 for o in result["off_grid"].values())
    named = result["shapes"]["square"]["template_named"]
    assert set(named) == {"free", "square", "circle", "triangle"}
    assert sum(named.values()) == 1
    assert result["seed"] == 3
    assert result["ours_method"] == RECOMMENDED_METHOD
    assert result["shapes"]["circle"]["flown"] == {}
    assert result["processing_samples"] == MAX_PATH_POINTS
    assert set(result["processing_ms"]) == set(METHODS)
    assert all(ms > 0 for ms in result["processing_ms"].values())


def test_the_timed_path_is_the_longest_a_drawn_path_holds() -> None:
    trace = longest_trace(CFG, seed=0, model=HandModel())
    assert len(trace.t_s) == len(trace.points_px) == MAX_PATH_POINTS
    assert np.all(np.diff(trace.t_s) > 0)
    assert trace.t_s[-1] > MAX_PATH_POINTS / 30.0  # at 30 fps, with frames dropped


def test_mouse_model_is_steadier_than_the_hand() -> None:
    hand = run_shape(TraceShape.SQUARE, CFG, seed=2, trials=3, fly=0, ours=RECOMMENDED_METHOD)
    mouse = run_shape(
        TraceShape.SQUARE, CFG, 2, trials=3, fly=0, ours=RECOMMENDED_METHOD, model=MOUSE_MODEL
    )
    assert mouse["raw"]["mean_m"] < hand["raw"]["mean_m"]
    assert mouse["samples_per_trace"] == round(5.52 * 30) + 1


def test_the_free_curve_is_smooth_random_and_fills_the_box() -> None:
    a = free_curve(np.random.default_rng(1), 1.0, np.array([0.0, 0.0, 1.0]))
    b = free_curve(np.random.default_rng(2), 1.0, np.array([0.0, 0.0, 1.0]))
    assert not np.allclose(a, b)
    for curve in (a, b):
        assert_allclose(curve[:, 1], 0.0)
        assert_allclose([curve[:, 0].min(), curve[:, 0].max()], [-0.5, 0.5])
        assert_allclose([curve[:, 2].min(), curve[:, 2].max()], [0.5, 1.5])
        step = np.diff(curve, axis=0)
        heading = np.unwrap(np.arctan2(step[:, 2], step[:, 0]))
        assert np.max(np.abs(np.diff(heading))) < np.deg2rad(10.0)  # no corner between samples


def test_a_free_curve_is_drawn_at_the_mean_speed_of_table_i() -> None:
    model = HandModel()
    speeds = [
        4.0 / model.draw_time_s[0],
        np.pi / model.draw_time_s[1],
        (1.0 + np.sqrt(5.0)) / model.draw_time_s[2],
    ]
    curve = free_curve(np.random.default_rng(3), 1.0, np.zeros(3))
    length_m = float(np.sum(np.linalg.norm(np.diff(curve, axis=0), axis=1)))
    assert draw_time_s(TraceShape.FREE, curve, model) == pytest.approx(
        length_m / np.mean(speeds), rel=1e-3
    )


@pytest.mark.parametrize("shape", TABLE_I_SHAPES)
def test_the_assisted_path_beats_our_smoother_on_the_paper_shapes(shape: TraceShape) -> None:
    result = run_shape(shape, CFG, seed=0, trials=4, fly=0, ours=RECOMMENDED_METHOD)
    assert result["recognised"][EXPECTED_KIND[shape]] == 4
    assert result["assisted"]["mean_m"] < 0.9 * result["ours"]["mean_m"]
    assert result["assisted"]["max_m"] < result["ours"]["max_m"]
    # the true shape, placed by least squares, is the bound: the fit comes within 20 % of it
    assert result["true_shape_fit"]["mean_m"] < result["ours"]["mean_m"]
    assert result["assisted"]["mean_m"] < 1.2 * result["true_shape_fit"]["mean_m"]


EXPECTED_KIND = {
    TraceShape.SQUARE: "polygon",
    TraceShape.CIRCLE: "circle",
    TraceShape.TRIANGLE: "polygon",
}


def test_free_curves_are_not_made_worse_nor_taken_for_circles() -> None:
    result = run_shape(TraceShape.FREE, CFG, seed=0, trials=6, fly=0, ours=RECOMMENDED_METHOD)
    assert result["recognised"]["circle"] == result["recognised"]["ellipse"] == 0
    assert result["recognised"]["free"] >= 5
    assert result["assisted"]["mean_m"] <= 1.05 * result["ours"]["mean_m"]


def test_the_text_report_has_the_assisted_row_and_the_confusion_table(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "tracing", "--trials", "1", "--fly", "0", "--seed", "3"]) == 0
    text = capsys.readouterr().out
    assert "assisted (shape fit)" in text
    assert "true / recognised" in text
    rows = [line.split() for line in text.splitlines() if line.startswith("  free ")]
    assert [len(r) for r in rows] == [7, 5]  # the fitter's kinds, then the template names
    assert all(sum(int(n) for n in r[1:]) == 1 for r in rows)


def test_the_template_recogniser_names_clean_shapes_and_rejects_a_free_curve() -> None:
    known = template_recogniser.templates(
        {s.value: shape_polyline(s, 1.0, np.zeros(3))[:, [0, 2]] for s in TABLE_I_SHAPES}
    )
    for shape in TABLE_I_SHAPES:
        clean = shape_polyline(shape, 1.0, np.zeros(3))[:, [0, 2]]
        turned = np.roll(clean[:-1], 7, axis=0)[::-1] * [1.3, 0.8] + [2.0, -1.0]
        name, score = template_recogniser.recognise(np.vstack([turned, turned[:1]]), known)
        assert name == shape.value
        assert score > template_recogniser.ACCEPT_SCORE
    wave = free_curve(np.random.default_rng(0), 1.0, np.zeros(3))[:, [0, 2]]
    assert template_recogniser.recognise(wave, known)[0] == "free"
    box = template_recogniser.place_in_box(np.array([[0.0, 0.0], [1.0, 2.0]]), wave)
    assert_allclose(box, [[-0.5, -0.5], [0.5, 0.5]])
