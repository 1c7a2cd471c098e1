"""A refused command leaves the session in a safe mode, never in the mode it was given in, where
the next gestures would mean something else; the snapshot's ``notice`` tells the operator."""

from __future__ import annotations

import numpy as np
import pytest
from session_poses import hand

from swarmpaint.config import Config
from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode
from swarmpaint.ui.protocol import encode_frame, read_message


def _draw_a_stroke(r):
    r.take_off()
    r.run(0.6, Gesture.ONE)
    r.run(0.3, Gesture.TWO)
    r.run(1.5, Gesture.ONE, pose=lambda t: hand(tip=(200 + 150 * t, 200)))
    r.run(0.3, Gesture.TWO)
    assert r.session.mode == Mode.DRAW
    assert len(r.session.path.strokes) == 1


def test_a_refused_fly_path_returns_to_hover_and_five_then_keeps_the_path(rig):
    # at 3 m/s no drone can brake inside the 2 m zone, and a line of five drones 0.6 m apart
    # spans 2.4 m: the fleet refuses to fly this path
    fast = Config().replace("trajectory", speed_mps=3.0).replace("swarm", max_speed_mps=3.0)
    r = rig(fast, n_drones=5)
    _draw_a_stroke(r)
    drawn = r.session.path.strokes[0].copy()
    r.run(0.7, Gesture.OKAY)
    if "fly_path" in r.names():
        pytest.skip("this fleet flies five drones in the default zone: no refusal to test")
    assert r.session.mode == Mode.HOVER
    assert str(r.fleet.state.phase) == "hovering"
    notice = r.session.snapshot()["notice"]
    assert notice["kind"] == "refused"
    assert notice["command"] == "fly_path"
    assert "hover mode" in notice["text"]
    assert r.session.refusals == 1
    assert any("fly_path refused" in e for e in r.session.events)
    # the operator, believing the swarm flies, shows five ("watch") and okay again: nothing happens
    r.run(1.0, Gesture.FIVE)
    r.run(1.0, Gesture.OKAY)
    assert r.session.mode == Mode.HOVER
    np.testing.assert_array_equal(r.session.path.strokes[0], drawn)
    assert "clear_path" not in r.names()


def test_a_refused_formation_shape_returns_to_hover_and_five_does_not_follow(rig):
    r = rig(n_drones=5)
    r.take_off()
    r.run(0.6, Gesture.ROCK)
    assert r.session.mode == Mode.FORMATION
    r.run(0.6, Gesture.TWO)  # a line of five drones does not fit the zone
    assert r.names() == ["take_off", "formation_mode"]
    assert r.session.mode == Mode.HOVER
    snap = r.session.snapshot()
    assert snap["notice"]["command"] == "line"
    assert snap["mode"] == "hover"
    assert read_message(encode_frame(snap))["mode"] == snap["mode"]  # what the screen gets
    r.run(1.0, Gesture.FIVE, pose=lambda t: hand(320 + 80 * t, 240))
    assert not r.session.following
    assert r.names() == ["take_off", "formation_mode"]


def test_an_ignored_request_is_a_notice_shown_for_a_while(rig):
    r = rig()
    assert r.session.snapshot()["notice"] is None
    assert r.session.request("land") == []
    notice = r.session.snapshot()["notice"]
    assert (notice["kind"], notice["command"]) == ("ignored", "land")
    assert notice["text"] == "land not possible in landed mode"
    assert notice["age_s"] == 0.0
    assert r.session.mode == Mode.LANDED
    r.run(5.0)
    assert r.session.snapshot()["notice"]["age_s"] == pytest.approx(5.0, abs=0.05)
    r.run(5.5)
    assert r.session.snapshot()["notice"] is None


def test_a_still_pen_then_okay_does_not_end_the_session(rig):
    # a path drawn without moving the tip is of zero length; its smoothing once asked for 710 TiB
    r = rig()
    r.take_off()
    r.run(0.6, Gesture.ONE)
    r.run(0.3, Gesture.TWO)
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=(300, 200)))
    r.run(0.3, Gesture.TWO)
    r.run(0.7, Gesture.OKAY)
    assert r.session.mode in (Mode.FLY_PATH, Mode.HOVER)
    r.run(3.0, Gesture.NONE)
    assert r.session.mode == Mode.HOVER
