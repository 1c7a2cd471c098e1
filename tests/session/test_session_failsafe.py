"""Failsafe: no hand (and no operator action) for ``session.hand_lost_land_s`` lands the swarm;
the snapshot counts down to it, and its warning says what the swarm does meanwhile."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpaint.config import Config
from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode


def _lost_for(r, seconds: float) -> float:
    """Hide the hand for ``seconds``; returns the time the hand was last seen."""
    last_seen_s = r.t_s - r.dt_s
    r.run(seconds, None)
    return last_seen_s


def test_hand_lost_for_the_configured_time_lands_the_swarm(rig):
    r = rig()
    r.take_off()
    last_seen_s = _lost_for(r, 10.0)
    failsafe = r.session.snapshot()["failsafe"]
    assert failsafe["reason"] == "hand lost"
    assert failsafe["land_after_s"] == 30.0
    assert failsafe["land_in_s"] == pytest.approx(30.0 - (r.t_s - r.dt_s - last_seen_s), abs=0.05)
    assert "land" not in r.names()
    r.run(20.5, None)
    landing = [c for c in r.commands if c.name == "land"]
    assert [(c.source, c.mode) for c in landing] == [("safety", Mode.LANDING)]
    assert landing[0].t_s - last_seen_s == pytest.approx(30.0, abs=r.dt_s + 1e-9)
    snap = r.session.snapshot()
    assert snap["failsafe"] is None  # landing: nothing left to count down
    assert snap["notice"]["kind"] == "failsafe"
    r.until(lambda: r.session.mode == Mode.LANDED, 20.0, gesture=None)
    assert not r.fleet.state.airborne.any()


def test_the_hand_coming_back_restarts_the_countdown(rig):
    r = rig(Config().replace("session", hand_lost_land_s=8.0))
    r.take_off()
    for _ in range(3):
        _lost_for(r, 6.0)
        assert r.session.snapshot()["failsafe"]["land_in_s"] == pytest.approx(2.0, abs=0.05)
        r.run(0.5, Gesture.NONE)  # a hand that is no command: the operator is there
        assert r.session.snapshot()["failsafe"] is None
    assert "land" not in r.names()
    assert r.session.mode == Mode.HOVER


def test_an_operator_screen_action_counts_as_the_operator_being_there(rig):
    r = rig(Config().replace("session", hand_lost_land_s=8.0))
    r.take_off()
    _lost_for(r, 6.0)
    t = np.linspace(0.0, 2.0, 40)
    fired = r.session.apply_action(
        {"type": "mouse_path", "points_px": np.column_stack([200 + 100 * t, 240 + 0 * t, t])}
    )
    assert [c.name for c in fired] == ["fly_path"]
    snap = r.session.snapshot()
    assert snap["failsafe"]["land_in_s"] == pytest.approx(8.0, abs=0.05)
    # the warning says what is true: the swarm flies the mouse path, and when it would land
    assert "hand lost: swarm flying the path; landing in 8 s" in snap["status"]["warnings"]
    r.run(3.0, None)
    assert "land" not in r.names()


def test_without_camera_frames_the_failsafe_names_the_camera(rig):
    r = rig()
    r.take_off()
    r.session.camera_ok = False
    _lost_for(r, 1.0)
    snap = r.session.snapshot()
    assert snap["failsafe"]["reason"] == "camera lost"
    assert any(
        w.startswith("camera lost: swarm holding position") for w in snap["status"]["warnings"]
    )


def test_no_failsafe_on_the_ground(rig):
    r = rig()
    r.run(60.0, None)
    assert r.names() == []
    assert r.session.snapshot()["failsafe"] is None


@pytest.mark.parametrize("seconds", [4.9, 3601.0])
def test_the_failsafe_time_is_checked_on_load(seconds):
    from swarmpaint.errors import ConfigError

    with pytest.raises(ConfigError, match=r"session\.hand_lost_land_s"):
        Config().replace("session", hand_lost_land_s=seconds)
