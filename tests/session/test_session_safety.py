"""Safety rules end to end: hand lost holds the swarm, emergency land overrides everything."""

from __future__ import annotations

import numpy as np
import pytest
from session_poses import hand

from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode
from swarmpaint.ui.protocol import encode_frame, read_message


def _flying_path(r):
    r.take_off()
    r.run(0.6, Gesture.ONE)
    t = np.linspace(0.0, 3.0, 60)
    r.session.mouse_path(np.column_stack([120 + 400 * t / 3, 240 + 0 * t, t]))
    r.run(3.0, Gesture.FIVE)
    assert str(r.fleet.state.phase) == "following_path"


def _following(r):
    r.take_off()
    r.run(0.6, Gesture.ROCK)
    r.run(0.6, Gesture.THREE)
    r.run(0.6, Gesture.FIVE)
    r.run(1.0, Gesture.FIVE, pose=lambda t: hand(320 + 100 * t, 240))
    assert r.session.following


@pytest.mark.parametrize("setup", [_flying_path, _following])
def test_losing_the_hand_holds_the_swarm_within_hand_lost_s(rig, setup):
    r = rig()
    setup(r)
    last_hand_s = r.t_s - r.dt_s
    fired = r.run(0.5, None)
    assert [(c.name, c.source) for c in fired] == [("hover", "safety")]
    assert fired[0].t_s - last_hand_s <= r.cfg.gestures.hand_lost_s + 1e-9
    assert str(r.fleet.state.phase) == "hovering"
    assert not r.session.following
    snap = r.session.snapshot()
    assert any("hand lost" in w for w in snap["status"]["warnings"])
    r.run(2.0, None)
    speeds = np.linalg.norm(r.fleet.state.velocities_mps, axis=1)
    assert speeds.max() < 0.1


def test_hand_lost_while_drawing_lifts_the_pen(rig):
    r = rig()
    r.take_off()
    r.run(0.6, Gesture.ONE)
    r.run(0.3, Gesture.TWO)
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=(200 + 100 * t, 150)))
    assert r.session.pen_is_down
    assert r.run(0.3, None) == []  # the swarm is hovering already: nothing to stop
    assert not r.session.pen_is_down
    r.run(1.0, Gesture.ONE, pose=lambda t: hand(tip=(400, 150 + 50 * t)))
    assert len(r.session.path.strokes) == 2


def test_take_off_is_not_interrupted_by_losing_the_hand(rig):
    r = rig()
    r.run(1.1, Gesture.THUMBS_UP)
    r.until(lambda: r.session.mode == Mode.HOVER, 20.0, gesture=None)
    assert r.names() == ["take_off"]


@pytest.mark.parametrize("where", ["taking_off", "hover", "draw", "path", "formation", "landing"])
def test_emergency_land_works_from_every_mode(rig, where):
    r = rig()
    if where == "taking_off":
        r.run(1.3, Gesture.THUMBS_UP)
    elif where == "path":
        _flying_path(r)
    elif where == "formation":
        _following(r)
    else:
        r.take_off()
        if where == "draw":
            r.run(0.6, Gesture.ONE)
        elif where == "landing":
            r.run(1.6, Gesture.THUMBS_UP)
            r.run(0.3, Gesture.NONE)
    fired = r.session.request("emergency_land")
    assert [(c.name, c.source) for c in fired] == [("emergency_land", "operator")]
    assert r.session.mode == Mode.EMERGENCY
    assert str(r.fleet.phase) == "emergency"
    # nothing the hand shows overrides it: a thumbs up held through the descent neither lands
    # "again" nor takes off once down; it must be shown anew
    r.until(lambda: r.session.mode == Mode.LANDED, 20.0, gesture=Gesture.THUMBS_UP)
    assert not r.fleet.state.airborne.any()
    r.run(2.0, Gesture.THUMBS_UP)
    assert r.session.commands[-1].name == "emergency_land"
    assert str(r.fleet.phase) == "landed"


def test_emergency_ignores_formation_gestures(rig):
    r = rig()
    _following(r)
    r.session.request("emergency_land")
    r.run(0.6, Gesture.FOUR)
    r.run(1.0, Gesture.FIVE, pose=lambda t: hand(600, 50))
    assert r.session.commands[-1].name == "emergency_land"
    assert str(r.fleet.phase) in ("emergency", "landed")


def test_operator_buttons(rig):
    r = rig()
    assert [c.name for c in r.session.request("take_off")] == ["take_off"]
    assert r.session.request("take_off") == []  # not while taking off
    r.until(lambda: r.session.mode == Mode.HOVER, 20.0)
    assert [c.source for c in r.session.request("land")] == ["operator"]
    r.until(lambda: r.session.mode == Mode.LANDED, 20.0)


def test_snapshot_follows_the_contract_and_is_json(rig):
    r = rig()
    r.run(0.5, Gesture.THUMBS_UP)
    snap = r.session.snapshot()
    assert set(snap) == {
        "t_s",
        "mode",
        "phase",
        "camera",
        "gesture",
        "pending",
        "path",
        "drones",
        "targets_m",
        "status",
        "gesture_map",
        "zone",
        "events",
        "notice",
        "failsafe",
    }
    assert snap["mode"] == "landed"
    assert snap["pending"]["command"] == "take_off"
    assert 0.4 < snap["pending"]["progress"] < 0.55
    assert snap["gesture"]["stable"] == "thumbs_up"
    assert snap["status"]["n_drones"] == 3
    assert snap["status"]["airborne"] == 0
    assert snap["camera"]["width_px"] == r.cfg.screen.width_px
    assert snap["zone"]["size_m"] == [2.0, 2.0, 2.0]
    assert len(snap["drones"]["positions_m"]) == 3
    assert read_message(encode_frame(snap))["mode"] == snap["mode"]  # what the screen gets
