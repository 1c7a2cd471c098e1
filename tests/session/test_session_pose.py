"""Hand pose (palm centre, size, roll, thumb-index) and the hand-to-formation mapping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.config import Config
from swarmpaint.gestures.pose import hand_pose
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Handedness, HandObservation
from swarmpaint.session import FormationPose, HandFormationMapper
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.swarm.safety import geofence_bounds


def _obs(lm: np.ndarray, w: int = 640, h: int = 480) -> HandObservation:
    return HandObservation(lm, Handedness.RIGHT, w, h, 0.0)


def _upright_hand() -> np.ndarray:
    """Wrist at (0.5, 0.8), middle MCP straight above it, thumb tip 0.1 left of index tip."""
    lm = np.zeros((21, 3))
    lm[:, :2] = [0.5, 0.6]
    lm[0, :2] = [0.5, 0.8]
    lm[[5, 9, 13, 17], :2] = [[0.45, 0.6], [0.5, 0.6], [0.55, 0.6], [0.6, 0.6]]
    lm[8, :2] = [0.45, 0.4]
    lm[4, :2] = [0.35, 0.4]
    return lm


def test_pose_of_a_known_hand():
    p = hand_pose(_obs(_upright_hand()), 100, 100)
    assert p.palm_center_px == pytest.approx([52.0, 64.0])
    assert p.palm_size_px == pytest.approx(20.0)
    assert p.roll_rad == pytest.approx(0.0)
    assert p.thumb_index_px == pytest.approx(10.0)
    assert p.thumb_index_ratio == pytest.approx(0.5)
    assert p.index_tip_px == pytest.approx([45.0, 40.0])


@settings(max_examples=60, deadline=None)
@given(
    angle=st.floats(-1.4, 1.4),
    scale=st.floats(0.3, 2.0),
    dx=st.floats(-0.3, 0.3),
    dy=st.floats(-0.3, 0.3),
)
def test_pose_is_equivariant_to_screen_moves(angle, scale, dx, dy):
    lm = _upright_hand()
    c, s = np.cos(angle), np.sin(angle)
    centre = np.array([0.5, 0.8])
    # clockwise on screen (y down) by `angle`
    rot = np.array([[c, -s], [s, c]])
    moved = lm.copy()
    moved[:, :2] = (lm[:, :2] - centre) @ rot.T * scale + centre + [dx, dy]
    a, b = hand_pose(_obs(lm), 100, 100), hand_pose(_obs(moved), 100, 100)
    assert b.roll_rad == pytest.approx(angle, abs=1e-9)
    assert b.palm_size_px == pytest.approx(scale * a.palm_size_px)
    assert b.thumb_index_ratio == pytest.approx(a.thumb_index_ratio)
    expect = (a.palm_center_px / 100 - centre) @ rot.T * scale + centre + [dx, dy]
    assert b.palm_center_px == pytest.approx(expect * 100)


def test_pose_of_the_synthetic_hand_matches_its_script():
    lm = pose_landmarks(Gesture.FIVE, (400.0, 200.0), 120.0)
    p = hand_pose(_obs(lm))
    assert p.palm_center_px == pytest.approx([400.0, 200.0], abs=1e-6)
    assert p.palm_size_px == pytest.approx(120.0)


def test_pose_rejects_bad_landmarks():
    from swarmpaint.errors import InputDataError

    with pytest.raises(InputDataError, match="21 finite"):
        hand_pose(_obs(np.full((21, 3), np.nan)))
    with pytest.raises(InputDataError, match="palm size is zero"):
        hand_pose(_obs(np.zeros((21, 3))))


@settings(max_examples=80, deadline=None)
@given(
    shape=st.sampled_from(list(Shape)),
    n=st.integers(1, 12),
    center=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-2, 5)),
    spacing=st.floats(0.0, 5.0),
    rotation=st.floats(-1.2, 1.2),
)
def test_clamped_formation_fits_the_geofence_at_a_safe_spacing(shape, n, center, spacing, rotation):
    cfg = Config()
    mapper = HandFormationMapper(cfg, n)
    pose = mapper.clamp(FormationPose(np.array(center), spacing, rotation), shape)
    s = cfg.session
    assert s.min_spacing_m <= pose.spacing_m <= s.max_spacing_m
    slots = formation_slots(shape, n, pose.center_m, pose.spacing_m, rotation)
    lo, hi = geofence_bounds(cfg.zone)
    fits = formation_slots(shape, n, np.zeros(3), s.min_spacing_m, rotation)
    if np.all(np.ptp(fits, axis=0)[:2] <= (hi - lo)[:2]):
        assert np.all(slots >= lo - 1e-9)
        assert np.all(slots <= hi + 1e-9)
        assert np.all(slots[:, 2] >= s.min_height_m - 1e-9)


def test_hand_target_follows_eq1_and_the_pinch_range():
    cfg = Config()
    from swarmpaint.gestures.pose import HandPose

    hand = HandPose(np.array([480.0, 120.0]), 150.0, 0.3, 150.0 * 1.0, np.zeros(2))
    t = HandFormationMapper(cfg, 3).target(hand)
    assert t.center_m == pytest.approx(
        [2 * (480 / 640 - 0.5), 2 * (150 / 200 - 0.5), 2 * (1 - 120 / 480)]
    )
    assert t.spacing_m == pytest.approx(0.75)  # ratio 1.0 halfway between 0.5 and 1.5
    assert t.rotation_rad == pytest.approx(-0.3)
