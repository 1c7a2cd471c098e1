"""Formation mode: shapes by gesture, the hand moves, turns and spreads the formation, freeze."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from session_poses import hand

from swarmpaint.config import Config
from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode
from swarmpaint.swarm.safety import min_separation_m, outside_geofence


def _enter_formation(r, shape=Gesture.THREE):
    r.take_off()
    r.run(0.6, Gesture.ROCK)
    r.run(0.6, shape)
    r.until(lambda: r.fleet.is_idle and str(r.fleet.state.phase) == "formation", 20.0)
    r.run(0.1)
    assert r.session.formations_reached == 1


@pytest.mark.parametrize(
    ("gesture", "shape"),
    [(Gesture.TWO, "line"), (Gesture.THREE, "triangle"), (Gesture.FOUR, "square")],
)
def test_shape_gestures_choose_the_formation(rig, gesture, shape):
    r = rig(n_drones=4)
    _enter_formation(r, gesture)
    assert r.names() == ["take_off", "formation_mode", shape]
    assert r.session.shape == shape
    pos = r.fleet.state.positions_m
    assert min_separation_m(pos) == pytest.approx(r.session.formation.spacing_m, abs=0.1)


def test_follow_moves_turns_and_spreads_the_formation(rig):
    r = rig()
    _enter_formation(r)
    r.run(0.6, Gesture.FIVE, pose=lambda t: hand(320, 240, 100, 0.0, 1.0))
    assert r.names()[-1] == "follow"
    # move right and up, turn the hand 0.5 rad clockwise on screen, open thumb and index
    target = hand(420, 160, 130, 0.5, 1.5)
    r.run(4.0, Gesture.FIVE, pose=lambda t: target)
    pose = r.session.formation
    s = r.cfg.session
    assert pose.center_m[0] == pytest.approx(2.0 * (420 / 640 - 0.5), abs=0.02)
    assert pose.center_m[2] == pytest.approx(2.0 * (1 - 160 / 480), abs=0.02)
    assert pose.center_m[1] == pytest.approx(2.0 * (130 / 200 - 0.5), abs=0.02)
    assert pose.rotation_rad == pytest.approx(-0.5, abs=0.01)
    assert pose.spacing_m == pytest.approx(s.max_spacing_m, abs=0.01)
    r.run(3.0, Gesture.FIVE, pose=lambda t: target)
    centroid = r.fleet.state.positions_m.mean(axis=0)
    assert centroid == pytest.approx(pose.center_m, abs=0.15)


def test_a_new_gesture_the_stabilizer_has_not_taken_yet_does_not_move_the_formation(rig):
    """While the hand changes from five to another gesture, the stabilizer still reads five for
    a moment; that hand's pose must not be followed (a thumbs up used to pull the formation
    towards the screen centre and turn it)."""
    r = rig()
    _enter_formation(r)
    r.run(0.6, Gesture.FIVE, pose=lambda t: hand(320, 240, 100, 0.0, 1.0))
    assert r.names()[-1] == "follow"
    r.run(3.0, Gesture.FIVE, pose=lambda t: hand(420, 160, 130, 0.5, 1.5))
    held = dataclasses.replace(r.session.formation)
    r.run(0.3, Gesture.FIVE, pose=lambda t: hand(200, 300, 60, -0.4, 0.8), raw=Gesture.THUMBS_UP)
    pose = r.session.formation
    np.testing.assert_allclose(pose.center_m, held.center_m, atol=1e-9)
    assert pose.rotation_rad == pytest.approx(held.rotation_rad, abs=1e-9)
    assert pose.spacing_m == pytest.approx(held.spacing_m, abs=1e-9)
    r.run(0.3, Gesture.FIVE, pose=lambda t: hand(200, 300, 60, -0.4, 0.8), raw=Gesture.FIVE)
    assert r.session.formation.center_m[0] < held.center_m[0]  # five again: it follows


def test_freeze_stops_following(rig):
    r = rig()
    _enter_formation(r)
    r.run(0.6, Gesture.FIVE)
    r.run(0.7, Gesture.OKAY, pose=lambda t: hand(100, 100))
    assert r.names()[-2:] == ["follow", "freeze"]
    frozen = r.session.formation.center_m.copy()
    r.run(1.0, Gesture.FIVE, pose=lambda t: hand(600, 400))  # five again: needs a new hold
    assert r.names()[-1] == "follow"
    r.run(0.2, Gesture.OKAY)
    r.run(0.6, Gesture.NONE, pose=lambda t: hand(100, 400))
    assert r.session.formation.center_m[0] > frozen[0]  # it followed while five was held


def test_hand_smoothing_has_the_configured_time_constant(rig):
    r = rig()
    _enter_formation(r)
    r.run(0.6, Gesture.FIVE)
    x0 = r.session.formation.center_m[0]
    tau = r.cfg.session.pose_smoothing_s
    r.run(tau, Gesture.FIVE, pose=lambda t: hand(480, 240))
    x_goal = 2.0 * (480 / 640 - 0.5)
    frac = (r.session.formation.center_m[0] - x0) / (x_goal - x0)
    assert frac == pytest.approx(1 - np.exp(-1), abs=0.05)


@pytest.mark.parametrize(
    "wild",
    [
        hand(-400, -300, 900, 3.0, 9.0),  # far off screen, huge palm, wide open
        hand(1200, 900, 1, -3.0, 0.0),  # off the other corner, tiny palm, pinched
        hand(320, 470, 40, 0.0, 0.0),  # near the floor, pinched
    ],
)
def test_nothing_the_hand_asks_leaves_the_geofence_or_breaks_the_safety_distance(rig, wild):
    r = rig(n_drones=5)
    _enter_formation(r, Gesture.FOUR)
    r.run(0.6, Gesture.FIVE)
    r.run(6.0, Gesture.FIVE, pose=lambda t: wild)
    pose = r.session.formation
    s = r.cfg.session
    assert s.min_spacing_m <= pose.spacing_m <= s.max_spacing_m
    assert abs(pose.rotation_rad) <= s.max_rotation_rad + 1e-12
    for positions, airborne in r.positions():
        up = positions[airborne]
        assert not outside_geofence(up, r.cfg.zone, tol_m=0.02).any()
        assert min_separation_m(up) >= r.cfg.swarm.safety_distance_m
    assert r.fleet.state.positions_m[:, 2].min() >= s.min_height_m - 0.1


def test_unsafe_spacing_range_is_refused():
    from swarmpaint.errors import ConfigError
    from swarmpaint.session import HandFormationMapper

    with pytest.raises(ConfigError, match="safety_distance_m"):
        Config().replace("session", min_spacing_m=0.1)
    unchecked = dataclasses.replace(
        Config(), session=dataclasses.replace(Config().session, min_spacing_m=0.1)
    )
    with pytest.raises(ConfigError, match="safety_distance_m"):
        HandFormationMapper(unchecked, 3).check()


def test_back_from_formation_hovers_in_place(rig):
    r = rig()
    _enter_formation(r)
    r.run(0.7, Gesture.THUMBS_UP)
    r.run(0.5, Gesture.NONE)
    assert r.session.mode == Mode.HOVER
    assert str(r.fleet.state.phase) == "hovering"
