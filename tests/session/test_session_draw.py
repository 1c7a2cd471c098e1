"""Drawing mode: pen down/up at the index tip, erase, clear, fly the path; mouse drawing."""

from __future__ import annotations

import numpy as np
import pytest
from session_poses import hand

from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode
from swarmpaint.trajectory.processing import screen_to_world


def _enter_draw(r):
    r.take_off()
    r.run(0.6, Gesture.ONE)
    r.run(0.3, Gesture.TWO)  # release the mode gesture; pen up is a no-op
    assert r.session.mode == Mode.DRAW


def _square_tip(t_s: float) -> tuple[float, float]:
    """The index tip around a 240 px square at 240 px/s, starting at (200, 120)."""
    corners = np.array([[200, 120], [440, 120], [440, 360], [200, 360], [200, 120]], float)
    s = min(t_s * 240.0, 960.0)
    k = min(int(s // 240), 3)
    return tuple(corners[k] + (corners[k + 1] - corners[k]) * (s - 240 * k) / 240)


def test_pen_down_draws_at_the_index_tip_and_pen_up_ends_the_stroke(rig):
    r = rig()
    _enter_draw(r)
    r.run(2.0, Gesture.ONE, pose=lambda t: hand(tip=(200 + 100 * t, 150)))
    r.run(0.5, Gesture.TWO, pose=lambda t: hand(tip=(500, 400)))
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=(100, 300 + 50 * t)))
    assert r.names()[-3:] == ["pen_down", "pen_up", "pen_down"]
    strokes = r.session.path.strokes
    assert len(strokes) == 2
    first = strokes[0]
    # the pen goes down after edit_hold_s, then follows the tip exactly
    assert first[0, 0] == pytest.approx(200 + 100 * 0.2, abs=3)
    assert np.allclose(first[:, 1], 150)
    assert first[-1, 0] == pytest.approx(400, abs=3)
    assert not np.any((np.abs(strokes[1][:, 0] - 500) < 1) & (np.abs(strokes[1][:, 1] - 400) < 1))
    assert np.allclose(strokes[1][:, 0], 100)


def test_a_hand_leaving_the_pen_gesture_draws_no_hook_at_the_end_of_the_stroke(rig):
    """The stabilizer still reads the pen for a moment after the hand changes gesture; the tip
    of a hand already showing another gesture (the raw classification) is not drawn."""
    r = rig()
    _enter_draw(r)
    r.run(2.0, Gesture.ONE, pose=lambda t: hand(tip=(200 + 100 * t, 150)))
    drawn = len(r.session.path)
    r.run(0.2, Gesture.ONE, pose=lambda t: hand(tip=(400, 150 + 400 * t)), raw=Gesture.TWO)
    assert len(r.session.path) == drawn
    assert np.allclose(np.concatenate(r.session.path.strokes)[:, 1], 150)
    r.run(0.2, Gesture.ONE, pose=lambda t: hand(tip=(400 + 100 * t, 150)), raw=Gesture.ONE)
    assert len(r.session.path) > drawn  # the pen again: it draws


def test_erase_removes_points_near_the_tip(rig):
    r = rig()
    _enter_draw(r)
    r.run(2.0, Gesture.ONE, pose=lambda t: hand(tip=(200 + 100 * t, 150)))
    n_before = len(r.session.path)
    r.run(0.6, Gesture.THREE, pose=lambda t: hand(tip=(300, 150)))
    pts = np.concatenate(r.session.path.strokes)
    assert "erase" in r.names()
    assert len(pts) < n_before
    assert np.min(np.abs(pts[:, 0] - 300)) >= r.cfg.trajectory.erase_radius_px - 1e-6
    assert len(r.session.path.strokes) == 2  # the stroke was cut in two


def test_clear_gesture_empties_the_path(rig):
    r = rig()
    _enter_draw(r)
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=(200 + 100 * t, 150)))
    r.run(0.7, Gesture.FIVE)
    assert r.names()[-1] == "clear_path"
    assert r.session.path.is_empty


def test_okay_with_nothing_drawn_flies_nothing(rig):
    r = rig()
    _enter_draw(r)
    r.run(0.7, Gesture.OKAY)
    assert "fly_path" not in r.names()
    assert r.session.mode == Mode.DRAW
    assert any("nothing to fly" in e for e in r.session.events)


def test_drawn_square_is_flown_along_the_processed_path(rig):
    r = rig()
    _enter_draw(r)
    r.run(4.3, Gesture.ONE, pose=lambda t: hand(tip=_square_tip(t)))
    r.run(0.3, Gesture.TWO)
    r.run(0.7, Gesture.OKAY)
    assert r.names()[-1] == "fly_path"
    assert r.session.mode == Mode.FLY_PATH
    path = r.session.processed_path
    assert path is not None
    # the processed path is the drawn square in metres (Eq. 1, y = 0 without depth)
    corners = screen_to_world(
        np.array([[200.0, 120.0], [440.0, 360.0]]), None, r.cfg.screen, r.cfg.zone
    )
    assert path.points_m[:, 0].min() == pytest.approx(corners[0, 0], abs=0.08)
    assert path.points_m[:, 0].max() == pytest.approx(corners[1, 0], abs=0.08)
    assert path.points_m[:, 2].max() == pytest.approx(corners[0, 2], abs=0.08)
    assert np.allclose(path.points_m[:, 1], 0.0)
    start = r.t_s
    r.until(lambda: r.session.mode == Mode.HOVER, 60.0, gesture=Gesture.FIVE)
    assert r.session.paths_flown == 1
    assert r.t_s - start > path.duration_s
    states = [s for s in r.states if str(s.phase) == "following_path" and s.path_progress > 0]
    centroids = np.array([s.positions_m.mean(axis=0) for s in states])
    d = np.linalg.norm(centroids[:, None, :] - path.points_m[None, :, :], axis=2).min(axis=1)
    assert d.mean() < 0.1


def test_mouse_path_is_processed_and_flown(rig):
    r = rig()
    r.take_off()
    t = np.linspace(0.0, 2.0, 60)
    pts = np.column_stack([160 + 160 * t, 240 + 0 * t, t])
    fired = r.session.mouse_path(pts)
    assert [c.name for c in fired] == ["fly_path"]
    assert fired[0].source == "mouse"
    assert r.session.mode == Mode.FLY_PATH
    path = r.session.processed_path
    assert path.points_m[0] == pytest.approx([-0.5, 0.0, 1.0], abs=0.05)
    assert path.points_m[-1] == pytest.approx([0.5, 0.0, 1.0], abs=0.05)
    r.until(lambda: r.session.mode == Mode.HOVER, 30.0, gesture=Gesture.FIVE)


def test_mouse_path_action_clips_off_screen_points_and_drops_repeated_times(rig):
    r = rig()
    r.take_off()
    points = [[-50, 100, 0.0], [100, 100, 0.1], [100, 100, 0.1], [700, 100, 0.5]]
    r.session.apply_action({"type": "mouse_path", "points_px": points})
    assert r.session.mode == Mode.FLY_PATH
    xs = r.session.processed_path.points_m[:, 0]
    half = r.cfg.zone.size_x_m / 2 - r.cfg.zone.margin_m
    assert xs.min() >= -half - 1e-9
    assert xs.max() <= half + 1e-9


def test_mouse_path_while_landed_is_ignored(rig):
    r = rig()
    assert r.session.mouse_path(np.array([[100, 100, 0.0], [200, 100, 1.0]])) == []
    assert r.session.mode == Mode.LANDED
    assert str(r.fleet.state.phase) == "landed"


def test_bad_actions_are_reported_not_raised(rig):
    r = rig()
    assert r.session.apply_action({"type": "launch_missiles"}) == []
    assert r.session.apply_action({"type": "mouse_path", "points_px": [[1, 2]]}) == []
    assert r.session.apply_action({}) == []
    # a recording edited by hand (or written by another program) can hold points of any kind
    for points in ("garbage", [[1, 2, 3], [4, 5]], [["x", 1, 2]], {"a": 1}, [[1, 2, None]]):
        assert r.session.apply_action({"type": "mouse_path", "points_px": points}) == []
    assert sum("bad action" in e for e in r.session.events) == 8
    assert any("mouse_path points must be numbers" in e for e in r.session.events)
