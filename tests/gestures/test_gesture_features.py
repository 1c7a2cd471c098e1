"""Feature invariances (translation, scale, in-plane rotation, mirror, missing z) and thumbs down."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.features import N_FEATURES, ORIENTATION, features
from swarmpaint.gestures.synthetic import SyntheticHand
from swarmpaint.gestures.types import GESTURES, Gesture

HANDS = SyntheticHand(n_people=8, seed=3).sample(Gesture.FIVE, np.random.default_rng(0), 1)
POOL = np.concatenate(
    [SyntheticHand(n_people=8, seed=3).sample(g, np.random.default_rng(1), 2) for g in GESTURES]
)[..., :2]
INVARIANT = np.r_[0 : ORIENTATION.start]


def _rotate(xy: np.ndarray, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return xy @ np.array([[c, -s], [s, c]]).T


hand_index = st.integers(0, len(POOL) - 1)


@settings(max_examples=60, deadline=None)
@given(hand_index, st.floats(-5, 5), st.floats(-5, 5), st.floats(0.01, 100.0))
def test_translation_and_scale_leave_every_feature_unchanged(
    i: int, dx: float, dy: float, scale: float
) -> None:
    xy = POOL[i]
    assert_allclose(features(xy * scale + [dx, dy]), features(xy), atol=1e-7)


@settings(max_examples=60, deadline=None)
@given(hand_index, st.floats(-np.pi, np.pi))
def test_in_plane_rotation_changes_only_the_orientation_block(i: int, angle: float) -> None:
    xy = POOL[i]
    assert_allclose(
        features(_rotate(xy, angle))[:, INVARIANT], features(xy)[:, INVARIANT], atol=1e-7
    )


@settings(max_examples=60, deadline=None)
@given(hand_index, st.floats(-np.pi, np.pi))
def test_mirror_image_gives_identical_features(i: int, angle: float) -> None:
    """Left vs right hand and palm vs back to the camera are mirror images in the image plane."""
    xy = _rotate(POOL[i], angle)
    assert_allclose(features(xy * [-1.0, 1.0]), features(xy), atol=1e-7)


def test_z_is_ignored_consistently() -> None:
    lm = HANDS[0]
    assert_allclose(features(lm), features(lm[:, :2]))
    assert features(lm).shape == (1, N_FEATURES)
    assert features(np.stack([lm, lm])).shape == (2, N_FEATURES)


def test_thumbs_down_differs_from_thumbs_up_in_orientation() -> None:
    up = SyntheticHand(n_people=4, seed=5).sample(Gesture.THUMBS_UP, np.random.default_rng(2), 20)
    xy = up[..., :2] * [640.0, 480.0]
    down = _rotate(xy - xy[:, :1], np.pi)
    f_up, f_down = features(xy), features(down)
    thumb_up_component = ORIENTATION.start + 2
    assert np.all(f_up[:, thumb_up_component] > 0.1)
    assert np.all(f_down[:, thumb_up_component] < -0.1)
    assert_allclose(f_up[:, INVARIANT], f_down[:, INVARIANT], atol=1e-7)


@pytest.mark.parametrize(
    "bad", [np.zeros((20, 3)), np.zeros((21, 4)), np.zeros((2, 3, 21, 3)), np.zeros((21,))]
)
def test_wrong_shapes_are_rejected(bad: np.ndarray) -> None:
    with pytest.raises(InputDataError, match="expected"):
        features(bad)


def test_nan_and_degenerate_hands_are_rejected() -> None:
    lm = HANDS[0].copy()
    lm[3, 0] = np.nan
    with pytest.raises(InputDataError, match="NaN"):
        features(lm)
    with pytest.raises(InputDataError, match="degenerate"):
        features(np.ones((21, 2)))
