"""Shape assist in the operator session: a finished stroke is fitted, suggested, accepted or kept.

Strokes are drawn by a scripted index tip through the real session, fleet and simulator on a fake
clock: a square that drifts slowly off its sides (the error the issue measured on real hands),
with tremor on top.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from session_poses import hand

from swarmpaint.config import Config
from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode
from swarmpaint.session.shape_assist import StillPen, fit_shape, simplify
from swarmpaint.trajectory.editing import DrawnPath
from swarmpaint.trajectory.processing import process_path, screen_to_world
from swarmpaint.trajectory.shapes import distances_to_polyline

SQUARE_PX = np.array([[200, 150], [440, 150], [440, 330], [200, 330], [200, 150]], float)
"""A 240 x 180 px rectangle on the 640 x 480 screen: a 0.75 m square in the 2 m x 2 m zone."""
SIDE_S = 1.0
"""Time to draw one side [s]."""


def _on_square(t_s: float) -> np.ndarray:
    k = min(int(t_s // SIDE_S), 3)
    f = min(t_s / SIDE_S - k, 1.0)
    return SQUARE_PX[k] + (SQUARE_PX[k + 1] - SQUARE_PX[k]) * f


def _wobbly_square(t_s: float) -> tuple[float, float]:
    """The index tip around :data:`SQUARE_PX` with a slow 10 px drift and a 1.5 px tremor."""
    drift = 10.0 * np.array([np.sin(0.9 * t_s + 0.3), np.cos(0.7 * t_s)])
    tremor = 1.5 * np.array([np.sin(2 * np.pi * 9 * t_s), np.cos(2 * np.pi * 8 * t_s)])
    x, y = _on_square(t_s) + drift + tremor
    return float(x), float(y)


def _spiral(t_s: float) -> tuple[float, float]:
    """A free curve: a spiral opening from 30 to 130 px in 1.5 turns (no line, arc or polygon)."""
    radius = 30.0 + 25.0 * t_s
    return 320.0 + radius * np.cos(2.4 * t_s), 240.0 + radius * np.sin(2.4 * t_s)


def _assist(mode: str) -> Config:
    return Config().replace("trajectory", shape_assist=mode)


def _enter_draw(r):
    r.take_off()
    r.run(0.6, Gesture.ONE)
    r.run(0.3, Gesture.TWO)  # release the mode gesture; pen up is a no-op
    assert r.session.mode == Mode.DRAW


def _draw(r, tip, seconds: float = 4.3, end: Gesture = Gesture.TWO):
    """Pen down, follow ``tip(t)`` for ``seconds``, then show ``end`` (pen up) for 0.3 s."""
    r.run(seconds, Gesture.ONE, pose=lambda t: hand(tip=tip(t)))
    r.run(0.3, end)


def _plane(points_px: np.ndarray, cfg: Config) -> np.ndarray:
    return screen_to_world(np.asarray(points_px, float), None, cfg.screen, cfg.zone)[:, [0, 2]]


def _suggested_square(r):
    _enter_draw(r)
    _draw(r, _wobbly_square)
    s = r.session.suggestion
    assert s is not None
    return s


# -- suggest ---------------------------------------------------------------------------------


def test_a_wobbly_square_gets_a_square_with_four_corners_suggested(rig):
    r = rig()
    s = _suggested_square(r)
    raw = r.session.path.strokes[0].copy()
    assert str(s.shape.kind) == "polygon"
    assert s.shape.label in ("square", "rectangle")  # the drift leaves the sides 0.70, 0.79 m
    assert s.shape.closed
    assert s.source == "hand"
    assert len(s.shape.corners_px) == 4
    # the fit keeps the drawn size and place: each corner within the drift (10 px) of the
    # square's corner, and it is a right-angled, equal-sided square in metres
    corners = s.shape.corners_px
    nearest = np.linalg.norm(corners[:, None] - SQUARE_PX[None, :4], axis=2).min(axis=1)
    assert nearest.max() < 15.0
    sides = np.diff(_plane(np.vstack([corners, corners[:1]]), r.cfg), axis=0)
    np.testing.assert_allclose(np.linalg.norm(sides, axis=1), 0.75, atol=0.05)
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", sides, np.roll(sides, -1, axis=0)), 0, atol=1e-9
    )
    # the suggestion only shows: the path is still the raw stroke
    np.testing.assert_array_equal(r.session.path.strokes[0], raw)
    assert r.session.path.shapes == [None]
    assert r.names()[-1] == "pen_up"
    text = f"{s.shape.label} suggested: four takes it, rock keeps the stroke"
    assert any(text in e for e in r.session.events)


def test_the_fitted_shape_runs_in_the_direction_of_travel_from_the_stroke_start(rig):
    r = rig()
    s = _suggested_square(r)
    raw = r.session.path.strokes[0]
    shape = s.shape.points_px
    assert np.linalg.norm(shape[0] - raw[0]) < 12.0

    # drawn clockwise on the screen (right, down, left, up): so is the shape (signed area > 0
    # with y down)
    def area(p):
        return 0.5 * np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1])

    assert area(raw) > 0
    assert area(shape) > 0


def test_the_snapshot_carries_the_suggestion_and_its_path_in_metres(rig):
    r = rig()
    s = _suggested_square(r)
    snap = r.session.snapshot()["path"]["suggestion"]
    assert snap["kind"] == "polygon"
    assert snap["label"] == s.shape.label
    assert snap["source"] == "hand"
    np.testing.assert_array_equal(snap["points_px"], s.shape.points_px)
    preview = np.asarray(snap["preview_m"])
    # the preview is the square the swarm would fly, in metres: 0.75 m a side, at y = 0
    np.testing.assert_allclose(np.ptp(preview[:, 0]), 0.75, atol=0.05)
    np.testing.assert_allclose(np.ptp(preview[:, 2]), 0.75, atol=0.05)
    np.testing.assert_allclose(preview[:, 1], 0.0)
    rows = [(g["gesture"], g["command"]) for g in r.session.snapshot()["gesture_map"]]
    assert ("four", "accept_shape") in rows
    assert ("rock", "keep_stroke") in rows


def test_accept_puts_the_fitted_square_in_and_it_is_flown_unsmoothed(rig):
    r = rig()
    s = _suggested_square(r)
    t_raw = r.session.path.stroke_arrays(0)[0]
    r.run(0.4, Gesture.FOUR)
    assert r.names()[-1] == "accept_shape"
    assert r.commands[-1].source == "gesture"
    assert r.session.suggestion is None
    assert r.session.path.shapes == ["polygon"]
    np.testing.assert_array_equal(r.session.path.strokes[0], s.shape.points_px)
    # the new samples span the old stroke's time, spread by arc length
    t_new, p_new, _ = r.session.path.stroke_arrays(0)
    assert (t_new[0], t_new[-1]) == (t_raw[0], t_raw[-1])
    step = np.linalg.norm(np.diff(p_new, axis=0), axis=1)
    np.testing.assert_allclose(np.diff(t_new), (t_raw[-1] - t_raw[0]) * step / step.sum())
    r.run(0.7, Gesture.OKAY)
    assert r.names()[-1] == "fly_path"
    flown = r.session.processed_path.points_m
    np.testing.assert_allclose(flown, s.preview_m)
    # flown as fitted, not smoothed: on the square's outline, every corner kept (within half
    # the resampling step)
    square_m = screen_to_world(s.shape.points_px, None, r.cfg.screen, r.cfg.zone)
    assert distances_to_polyline(flown, square_m).max() < 1e-9
    corners_m = screen_to_world(s.shape.corners_px, None, r.cfg.screen, r.cfg.zone)
    to_corner = np.linalg.norm(corners_m[:, None] - flown[None], axis=2).min(axis=1)
    assert to_corner.max() <= r.cfg.trajectory.spacing_m / 2
    r.until(lambda: r.session.mode == Mode.HOVER, 60.0, gesture=Gesture.FIVE)
    states = [s for s in r.states if str(s.phase) == "following_path" and s.path_progress > 0]
    centroids = np.array([st.positions_m.mean(axis=0) for st in states])
    assert distances_to_polyline(centroids, flown).mean() < 0.1


def test_keep_leaves_the_raw_stroke(rig):
    r = rig()
    _suggested_square(r)
    raw = r.session.path.strokes[0].copy()
    r.run(0.4, Gesture.ROCK)
    assert r.names()[-1] == "keep_stroke"
    assert r.session.suggestion is None
    np.testing.assert_array_equal(r.session.path.strokes[0], raw)
    assert r.session.path.shapes == [None]
    assert any("not taken: stroke kept as drawn" in e for e in r.session.events)
    r.run(0.4, Gesture.FOUR)  # nothing left to accept
    assert "accept_shape" not in r.names()


def test_a_new_stroke_without_an_answer_keeps_the_raw_one(rig):
    r = rig()
    _suggested_square(r)
    raw = r.session.path.strokes[0].copy()
    r.run(0.6, Gesture.ONE, pose=lambda t: hand(tip=(100 + 50 * t, 400)))
    assert r.session.suggestion is None
    np.testing.assert_array_equal(r.session.path.strokes[0], raw)
    assert len(r.session.path.strokes) == 2
    assert any("not taken: stroke kept as drawn" in e for e in r.session.events)
    assert r.session.snapshot()["path"]["suggestion"] is None


def test_flying_without_an_answer_flies_the_raw_stroke(rig):
    r = rig()
    _suggested_square(r)
    t_s, points_px, _ = r.session.path.to_arrays()
    r.run(0.7, Gesture.OKAY)
    assert r.names()[-2:] == ["pen_up", "fly_path"]
    raw = process_path(t_s, points_px, None, r.cfg, stroke_starts=[0])
    np.testing.assert_allclose(r.session.processed_path.points_m, raw.points_m)
    assert r.session.suggestion is None


def test_leaving_drawing_mode_drops_the_suggestion(rig):
    r = rig()
    _suggested_square(r)
    r.run(0.7, Gesture.THUMBS_UP)
    assert r.session.mode == Mode.HOVER
    assert r.session.suggestion is None
    assert r.session.path.shapes == [None]


def test_the_gestures_answer_only_while_a_shape_is_suggested(rig):
    r = rig()
    _enter_draw(r)
    r.run(0.6, Gesture.FOUR)
    r.run(0.6, Gesture.ROCK)
    assert "accept_shape" not in r.names()
    assert "keep_stroke" not in r.names()
    assert r.session.pending is None


def test_operator_buttons_answer_too_and_say_when_there_is_nothing_to_answer(rig):
    r = rig()
    _enter_draw(r)
    assert r.session.request("accept_shape") == []
    assert r.session.notice.kind == "ignored"
    assert "no shape suggested" in r.session.notice.text
    r.run(0.3, Gesture.TWO)
    _draw(r, _wobbly_square)
    fired = r.session.apply_action({"type": "accept_shape"})
    assert [(c.name, c.source) for c in fired] == [("accept_shape", "operator")]
    assert r.session.path.shapes == ["polygon"]


# -- automatic, off, free curves ---------------------------------------------------------------


def test_automatic_puts_the_shape_in_at_pen_up(rig):
    r = rig(_assist("automatic"))
    _enter_draw(r)
    _draw(r, _wobbly_square)
    assert r.names()[-2:] == ["pen_up", "accept_shape"]
    assert r.commands[-1].source == "assist"
    assert r.session.path.shapes == ["polygon"]
    assert r.session.suggestion is None
    corners = r.session.path.strokes[0]
    assert len(corners) == 6  # start on a side, four corners, back to the start


def test_automatic_fits_a_stroke_ended_by_flying(rig):
    r = rig(_assist("automatic"))
    _enter_draw(r)
    _draw(r, _wobbly_square, end=Gesture.OKAY)
    r.run(0.5, Gesture.OKAY)
    assert r.names()[-3:] == ["pen_down", "accept_shape", "fly_path"]
    assert r.session.path.shapes == ["polygon"]


def test_off_fits_nothing_and_a_still_pen_draws_on(rig):
    r = rig(_assist("off"))
    _enter_draw(r)
    _draw(r, lambda t: _wobbly_square(min(t, 4.0)), seconds=5.5)
    assert r.session.suggestion is None
    assert r.session.path.shapes == [None]
    assert r.names()[-2:] == ["pen_down", "pen_up"]
    assert r.session.snapshot()["path"]["suggestion"] is None


def test_a_free_curve_gets_no_suggestion(rig):
    for mode in ("suggest", "automatic"):
        r = rig(_assist(mode))
        _enter_draw(r)
        _draw(r, _spiral, seconds=4.0)
        assert r.session.suggestion is None
        assert r.session.path.shapes == [None]
        assert "accept_shape" not in r.names()


# -- ending a stroke -------------------------------------------------------------------------


def _draw_and_rest(r):
    """Draw the wobbly square and hold the tip still at its end for assist_hold_s and a bit."""
    hold_s = r.cfg.trajectory.assist_hold_s
    r.run(4.2 + hold_s + 0.1, Gesture.ONE, pose=lambda t: hand(tip=_wobbly_square(min(t, 4.2))))


def test_holding_the_pen_still_ends_the_stroke(rig):
    r = rig()
    _enter_draw(r)
    _draw_and_rest(r)
    assert r.names()[-1] == "pen_down"  # no pen-up gesture was shown
    assert r.session.suggestion is not None
    assert any("pen held still: stroke ended" in e for e in r.session.events)
    # resting on: nothing more is drawn, and the suggestion stands
    n = len(r.session.path)
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=_wobbly_square(4.2)))
    assert len(r.session.path) == n
    assert r.session.suggestion is not None
    r.run(0.4, Gesture.FOUR)
    assert r.names()[-1] == "accept_shape"
    assert r.session.path.shapes == ["polygon"]


def test_moving_on_from_a_rest_starts_the_next_stroke(rig):
    r = rig()
    _enter_draw(r)
    _draw_and_rest(r)
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=(int(_wobbly_square(4.2)[0]) + 60 * t, 150)))
    assert len(r.session.path.strokes) == 2
    assert r.session.pen_is_down
    assert r.session.suggestion is None  # a new stroke without an answer: kept as drawn
    assert r.session.path.shapes == [None, None]


def test_a_pen_up_after_a_rest_keeps_the_suggestion(rig):
    r = rig()
    _enter_draw(r)
    _draw_and_rest(r)
    r.run(0.4, Gesture.TWO)
    assert r.names()[-1] == "pen_up"
    assert r.session.suggestion is not None
    assert len(r.session.path.strokes) == 1


def test_a_pause_right_after_pen_down_does_not_end_the_stroke(rig):
    r = rig()
    _enter_draw(r)
    r.run(1.5, Gesture.ONE, pose=lambda t: hand(tip=(200, 150)))
    assert r.session.pen_is_down


def test_losing_the_hand_while_drawing_ends_the_stroke_with_a_suggestion(rig):
    r = rig()
    _enter_draw(r)
    r.run(4.2, Gesture.ONE, pose=lambda t: hand(tip=_wobbly_square(t)))
    r.run(0.5, None)
    assert r.session.mode == Mode.DRAW
    assert not r.session.pen_is_down
    assert r.session.suggestion is not None


def test_a_stroke_once_answered_is_not_suggested_again(rig):
    r = rig()
    _enter_draw(r)
    _draw_and_rest(r)
    r.run(0.4, Gesture.ROCK)  # keep it; the pen is still down, resting
    assert r.names()[-1] == "keep_stroke"
    r.run(0.5, None)  # the hand is lost: the pen lifts, with nothing drawn since
    assert not r.session.pen_is_down
    assert r.session.suggestion is None


def test_a_still_pen_is_told_apart_from_a_slow_one():
    pen = StillPen(radius_px=8.0, hold_s=0.6)
    t = np.arange(0.0, 2.0, 0.02)
    slow = [pen.rested(np.array([100.0 + 20.0 * s, 100.0]), s) for s in t]
    assert not any(slow)
    rests = [pen.rested(np.array([200.0 + 3.0 * np.sin(9 * s), 100.0]), 2.0 + s) for s in t]
    assert sum(rests) == 1  # it comes to rest once
    assert t[int(np.argmax(rests))] == pytest.approx(0.6, abs=0.03)
    assert pen.resting(np.array([205.0, 100.0]))
    assert not pen.resting(np.array([220.0, 100.0]))  # moved off the spot
    assert not pen.resting(np.array([205.0, 100.0]))  # and that rest is over


# -- mouse strokes ---------------------------------------------------------------------------


def _mouse_square(t0_s: float = 0.0) -> np.ndarray:
    t = np.arange(0.0, 4.0, 1 / 60)
    xy = np.array([_wobbly_square(s) for s in t])
    return np.column_stack([xy, t0_s + t])


def test_a_wobbly_mouse_square_is_suggested_and_flown_once_accepted(rig):
    r = rig()
    r.take_off()
    assert r.session.mouse_path(_mouse_square()) == []
    assert r.session.mode == Mode.DRAW
    s = r.session.suggestion
    assert s is not None
    assert s.source == "mouse"
    assert len(s.shape.corners_px) == 4
    assert str(r.fleet.state.phase) == "hovering"
    fired = r.session.request("accept_shape")
    assert [(c.name, c.source) for c in fired] == [
        ("accept_shape", "operator"),
        ("fly_path", "mouse"),
    ]
    assert r.session.mode == Mode.FLY_PATH
    np.testing.assert_allclose(r.session.processed_path.points_m, s.preview_m)


def test_a_mouse_stroke_kept_as_drawn_is_flown_as_drawn(rig):
    r = rig()
    r.take_off()
    points = _mouse_square()
    r.session.mouse_path(points)
    fired = r.session.request("keep_stroke")
    assert [c.name for c in fired] == ["keep_stroke", "fly_path"]
    raw = process_path(points[:, 2], points[:, :2], None, r.cfg, r.cfg.trajectory.mouse_method)
    np.testing.assert_allclose(r.session.processed_path.points_m, raw.points_m)


def test_a_mouse_square_in_automatic_mode_is_flown_fitted_at_once(rig):
    r = rig(_assist("automatic"))
    r.take_off()
    fired = r.session.mouse_path(_mouse_square())
    assert [(c.name, c.source) for c in fired] == [
        ("accept_shape", "assist"),
        ("fly_path", "mouse"),
    ]
    assert r.session.path.shapes == ["polygon"]


def test_a_ruler_straight_mouse_line_is_flown_at_once(rig):
    """A fit that would change nothing visible is not worth a question."""
    r = rig()
    r.take_off()
    t = np.linspace(0.0, 2.0, 60)
    fired = r.session.mouse_path(np.column_stack([160 + 160 * t, 240 + 0 * t, t]))
    assert [c.name for c in fired] == ["fly_path"]
    assert r.session.suggestion is None


def test_a_new_mouse_stroke_replaces_an_unanswered_one(rig):
    r = rig()
    r.take_off()
    r.session.mouse_path(_mouse_square())
    t = np.linspace(0.0, 2.0, 60)
    fired = r.session.mouse_path(np.column_stack([160 + 160 * t, 240 + 0 * t, t]))
    assert [c.name for c in fired] == ["fly_path"]
    assert any("not taken: stroke kept as drawn" in e for e in r.session.events)


# -- the pieces --------------------------------------------------------------------------------


def test_fit_shape_works_in_metres_so_a_screen_square_is_a_flown_rectangle():
    cfg = Config()
    t = np.linspace(0.0, 4.0, 400)
    screen_square = np.array([(_on_square(s) - SQUARE_PX[0]) * [1, 4 / 3] + 100 for s in t])
    wobble = 3.0 * np.column_stack([np.sin(1.3 * t), np.cos(0.8 * t)])
    shape = fit_shape(screen_square + wobble, cfg)
    assert shape is not None
    assert shape.label == "rectangle"  # 240 x 240 px is 0.75 m x 1.0 m
    assert not shape.changes_nothing
    ideal = fit_shape(np.array([[100.0, 100.0], [300.0, 100.0]]), cfg)
    assert ideal is not None
    assert str(ideal.kind) == "line"
    assert ideal.changes_nothing  # already ideal: nothing to ask


def test_with_a_grid_the_suggested_square_has_its_corners_on_the_grid_in_metres():
    """A 1 m square (320 x 240 px) drawn 2 cm right of and 2 cm above x -0.5..0.5 m, z 0.5..1.5 m
    lands on the lines of a 0.25 m grid; with no grid it stays where it was drawn."""
    t = np.linspace(0.0, 4.0, 400)
    corners_px = np.array([[160, 120], [480, 120], [480, 360], [160, 360]], float)
    loop = np.vstack([corners_px, corners_px[:1]])
    side = np.minimum(t.astype(int), 3)
    drawn = loop[side] + (loop[side + 1] - loop[side]) * (t - side)[:, None]
    drawn += [6.4, -4.8] + 1.5 * np.column_stack([np.sin(1.3 * t), np.cos(0.8 * t)])
    snapped = fit_shape(drawn, Config().replace("trajectory", snap_grid_m=0.25))
    assert snapped is not None
    assert snapped.label == "square"
    box_m = np.sort(_plane(snapped.corners_px, Config()), axis=0)[[0, -1]]
    np.testing.assert_allclose(box_m, [[-0.5, 0.5], [0.5, 1.5]], atol=1e-9)
    kept = fit_shape(drawn, Config())
    assert kept is not None
    kept_m = np.sort(_plane(kept.corners_px, Config()), axis=0)[[0, -1]]
    np.testing.assert_allclose(kept_m, [[-0.48, 0.52], [0.52, 1.52]], atol=0.01)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0, 640), st.floats(0, 480)), min_size=2, max_size=40),
    st.floats(0.0, 100.0),
    st.floats(0.01, 10.0),
)
def test_a_replaced_stroke_is_timed_by_arc_length_over_the_old_span(points, t0_s, span_s):
    xy = np.array(points)
    assume(np.hypot(*np.diff(xy, axis=0).T).sum() > 1e-6)  # a stroke, not one point (subnormals)
    path = DrawnPath()
    path.pen_down()
    path.append(10.0, 10.0, t0_s)
    path.append(20.0, 10.0, t0_s + span_s)
    path.pen_up()
    before = path.revision
    path.replace_stroke(0, points, "polygon")
    t, p, palm = path.stroke_arrays(0)
    assert path.revision > before
    assert t[0] == t0_s
    assert t[-1] == pytest.approx(t0_s + span_s)
    assert np.all(np.diff(t) > 0)
    steps = np.hypot(*np.diff(p, axis=0).T)
    np.testing.assert_allclose(np.diff(t), span_s * steps / steps.sum(), rtol=1e-6, atol=1e-9)
    assert np.all(np.isnan(palm))


def test_a_replaced_stroke_takes_the_palm_size_along_its_length():
    path = DrawnPath()
    path.pen_down()
    for k in range(11):
        path.append(10.0 * k, 0.0, 0.1 * k, palm_px=100.0 + 10.0 * k)
    path.pen_up()
    path.replace_stroke(0, [[0.0, 5.0], [50.0, 5.0], [100.0, 5.0]], "line")
    np.testing.assert_allclose(path.to_arrays()[2], [100.0, 150.0, 200.0])


def test_thinning_leaves_a_fitted_stroke_whole():
    path = DrawnPath(max_points=40)
    path.pen_down()
    for k in range(10):
        path.append(float(k), 0.0, float(k))
    path.pen_up()
    square = [[0, 0], [50, 0], [50, 50], [0, 50], [0, 0]]
    path.replace_stroke(0, square, "polygon")
    path.pen_down()
    for k in range(200):
        path.append(100.0 + k, 100.0, 20.0 + k)
    np.testing.assert_array_equal(path.strokes[0], square)
    assert len(path) <= 40


def test_a_fitted_stroke_that_does_not_fit_in_the_path_is_refused_with_a_reason():
    path = DrawnPath(max_points=10)
    path.pen_down()
    for k in range(5):
        path.append(float(k), 0.0, float(k))
    path.pen_up()
    with pytest.raises(Exception, match="does not fit in the drawn path"):
        path.replace_stroke(0, np.column_stack([np.arange(20.0), np.zeros(20)]), "line")


def test_exact_strokes_are_not_smoothed_by_processing():
    cfg = Config()
    square = np.array([[200, 150], [440, 150], [440, 330], [200, 330], [200, 150]], float)
    t = np.arange(5.0)
    square_m = screen_to_world(square, None, cfg.screen, cfg.zone)
    exact = process_path(t, square, None, cfg, stroke_starts=[0], exact_starts=[0])
    smoothed = process_path(t, square, None, cfg, stroke_starts=[0])
    assert distances_to_polyline(exact.points_m, square_m).max() < 1e-9
    assert distances_to_polyline(smoothed.points_m, square_m).max() > 0.01


def test_simplify_keeps_corners_and_stays_within_its_tolerance():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]], float)
    dense = np.concatenate(
        [
            a + np.linspace(0, 1, 50, endpoint=False)[:, None] * (b - a)
            for a, b in itertools.pairwise(square)
        ]
        + [square[-1:]]
    )
    np.testing.assert_array_equal(simplify(dense, 0.01), square)
    theta = np.linspace(0, 2 * np.pi, 721)
    circle = 100 * np.column_stack([np.cos(theta), np.sin(theta)])
    thin = simplify(circle, 0.25)
    assert len(thin) < 80
    assert distances_to_polyline(circle, thin).max() <= 0.25 + 1e-9


def test_an_answer_gesture_taken_by_another_draw_command_is_refused_by_name():
    from swarmpaint.errors import ConfigError
    from swarmpaint.session import GestureMap

    cfg = Config().replace("session", draw_accept_shape="okay")
    with pytest.raises(ConfigError, match=r"session\.draw_accept_shape = 'okay' is also"):
        GestureMap(cfg)
