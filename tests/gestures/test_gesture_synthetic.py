"""The synthetic hand generator and scripted poses."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.pose import hand_pose
from swarmpaint.gestures.synthetic import RECIPES, SyntheticHand, pose_landmarks
from swarmpaint.gestures.types import GESTURES, Gesture
from swarmpaint.perception.types import Handedness, HandObservation


def _thumb_angle_deg(lm: np.ndarray, size: np.ndarray) -> np.ndarray:
    px = lm[..., :2] * size[:, None, :]
    v = px[:, 4] - px[:, 2]
    return np.degrees(np.arctan2(v[:, 0], -v[:, 1]))


def test_every_gesture_has_recipes_and_samples_are_finite() -> None:
    gen = SyntheticHand(n_people=5, seed=0)
    rng = np.random.default_rng(0)
    for g in GESTURES:
        assert RECIPES[g]
        lm = gen.sample(g, rng, 30)
        assert lm.shape == (30, 21, 3)
        assert np.isfinite(lm).all()
        assert 0.0 < np.median(lm[..., 0]) < 1.0
        assert 0.0 < np.median(lm[..., 1]) < 1.0


def test_thumbs_up_points_up_and_thumbs_down_points_down() -> None:
    gen = SyntheticHand(n_people=6, seed=2)
    rng = np.random.default_rng(4)
    lm, _, size = gen.sample_people(Gesture.THUMBS_UP, rng, 200)
    # landmark noise moves the measured angle by a few degrees around the 65-degree limit
    assert np.all(np.abs(_thumb_angle_deg(lm, size)) <= 75.0)
    lm, _, size = gen.sample_people(Gesture.NONE, rng, 3000)
    assert np.mean(np.abs(_thumb_angle_deg(lm, size)) > 100.0) > 0.1


def test_populations_differ_by_seed_and_repeat_for_the_same_seed() -> None:
    a, b = SyntheticHand(seed=1).people, SyntheticHand(seed=2).people
    assert not np.allclose(a.phalanx, b.phalanx)
    assert_allclose(SyntheticHand(seed=1).people.phalanx, a.phalanx)


@pytest.mark.parametrize("gesture", list(Gesture))
@pytest.mark.parametrize("roll", [-0.6, 0.0, 0.4])
def test_pose_landmarks_match_hand_pose(gesture: Gesture, roll: float) -> None:
    lm = pose_landmarks(gesture, (300.0, 200.0), 90.0, roll, image_size_px=(640, 480), seed=3)
    obs = HandObservation(lm, Handedness.RIGHT, 640, 480, 0.0)
    pose = hand_pose(obs)
    assert_allclose(pose.palm_center_px, [300.0, 200.0], atol=1e-6)
    assert pose.palm_size_px == pytest.approx(90.0, rel=1e-6)
    if gesture is Gesture.THUMBS_UP:
        thumb = obs.landmarks_px[4, :2] - obs.landmarks_px[2, :2]
        assert np.arctan2(thumb[0], -thumb[1]) == pytest.approx(roll, abs=1e-6)
    else:
        assert pose.roll_rad == pytest.approx(roll, abs=1e-6)
    assert_allclose(lm, pose_landmarks(gesture, (300.0, 200.0), 90.0, roll, seed=3))


def test_pinch_closes_the_thumb_on_the_index_tip() -> None:
    def gap(pinch: float) -> float:
        lm = pose_landmarks(Gesture.FIVE, (320, 240), 100.0, pinch=pinch)
        obs = HandObservation(lm, Handedness.LEFT, 640, 480, 0.0)
        return hand_pose(obs).thumb_index_px

    gaps = [gap(p) for p in (0.0, 0.5, 1.0)]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 20.0  # within 20 % of the palm size
    with pytest.raises(InputDataError, match="pinch"):
        pose_landmarks(Gesture.FIVE, (320, 240), 100.0, pinch=1.5)


def test_left_hand_is_the_mirror_of_the_right() -> None:
    right = pose_landmarks(Gesture.ROCK, (320, 240), 100.0, image_size_px=(640, 480))
    left = pose_landmarks(
        Gesture.ROCK, (320, 240), 100.0, image_size_px=(640, 480), handedness=Handedness.LEFT
    )
    assert_allclose(left[:, 0] * 640 - 320, -(right[:, 0] * 640 - 320), atol=1e-9)
    assert_allclose(left[:, 1], right[:, 1])


def _hand_frame(recipe_index: int, gesture: Gesture, n: int = 400) -> np.ndarray:
    from swarmpaint.gestures import synthetic

    rng = np.random.default_rng(4)
    people = synthetic.HandPeople.random(rng, n)
    recipe = RECIPES[gesture][recipe_index]
    joints = synthetic._sample_joints(recipe, people, rng)
    return synthetic._articulate(people, joints, recipe.thumb, rng)


def test_flexed_fingers_converge_towards_the_thumb_side() -> None:
    """In a fist the little and ring fingertips lie nearer the thumb side than their knuckles."""
    fist = _hand_frame(0, Gesture.NONE)  # x points to the thumb side
    shift = fist[:, [16, 20], 0] - fist[:, [13, 17], 0]
    assert np.mean(shift[:, 1]) > 0.08
    assert np.mean(shift[:, 0]) > 0.03
    open_hand = _hand_frame(0, Gesture.FIVE)  # extended fingers keep their splay
    assert np.mean(open_hand[:, 20, 0] - open_hand[:, 17, 0]) < 0.0


def test_about_half_of_the_raised_thumbs_bend_backwards() -> None:
    """The thumb's IP joint (landmark 3) bulges to the back of the hand or, hyperextended, to
    the palm side of the line from its MCP (2) to the tip (4)."""
    for gesture, index, lo, hi in ((Gesture.THUMBS_UP, 0, 0.35, 0.65), (Gesture.NONE, 0, 0, 0)):
        hand = _hand_frame(index, gesture)
        chord = hand[:, 4] - hand[:, 2]
        chord /= np.linalg.norm(chord, axis=1, keepdims=True)
        off = hand[:, 3] - hand[:, 2]
        off -= np.sum(off * chord, axis=1, keepdims=True) * chord
        palm_side = off[:, 2] > 0  # z points to the palm side
        assert lo <= palm_side.mean() <= hi, gesture


def _palm_tilt_deg(lm: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Angle between the palm plane's normal (wrist, index and little knuckles) and the camera axis."""
    p = lm * np.c_[size, size[:, :1]][:, None]
    normal = np.cross(p[:, 5] - p[:, 0], p[:, 17] - p[:, 0])
    return np.degrees(np.arccos(np.abs(normal[:, 2]) / np.linalg.norm(normal, axis=1)))


def test_command_poses_are_shown_less_steeply_than_none_and_thumb_poses() -> None:
    """Commands tilt up to 60 degrees, ``none`` up to 70, thumb poses up to 85 (side views)."""
    gen = SyntheticHand(n_people=8, seed=3, noise_rel=(0.0, 0.0))
    steep = {}
    for g in (Gesture.ONE, Gesture.NONE, Gesture.THUMBS_UP):
        lm, _, size = gen.sample_people(g, np.random.default_rng(0), 3000)
        steep[g] = float(np.mean(_palm_tilt_deg(lm, size) > 66.0))
    assert steep[Gesture.ONE] < 0.03
    assert steep[Gesture.NONE] > 0.06
    assert steep[Gesture.THUMBS_UP] > 0.15
