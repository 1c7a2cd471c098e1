"""The temporal stabilizer with a fake clock (timestamps only, no sleeping)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.config import GestureConfig
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.gestures.stabilizer import GestureStabilizer
from swarmpaint.gestures.types import GESTURES, Gesture, GestureEstimate


def est(gesture: Gesture, p: float = 0.95) -> GestureEstimate:
    probs = np.full(len(GESTURES), (1.0 - p) / (len(GESTURES) - 1))
    probs[GESTURES.index(gesture)] = p
    return GestureEstimate(gesture, p, probs)


def feed(stab: GestureStabilizer, gesture: Gesture, t0: float, n: int, dt: float, p: float = 0.95):
    out = None
    for i in range(n):
        out = stab.update(est(gesture, p), t0 + i * dt)
    return out


def test_a_steady_gesture_becomes_stable_and_held_time_grows() -> None:
    stab = GestureStabilizer(GestureConfig())
    s = feed(stab, Gesture.ROCK, 0.0, 31, 1 / 30)
    assert s.gesture is Gesture.ROCK
    assert s.hand_present
    assert s.confidence > 0.9
    s2 = feed(stab, Gesture.ROCK, 31 / 30, 30, 1 / 30)
    assert s2.held_s == pytest.approx(s.held_s + 1.0, abs=1e-9)
    assert s.held_s > 0.9


@settings(max_examples=80, deadline=None)
@given(st.floats(5.0, 120.0), st.integers(5, 40), st.sampled_from(list(Gesture)))
def test_a_single_frame_flicker_never_changes_the_stable_gesture(
    fps: float, at: int, other: Gesture
) -> None:
    dt = 1.0 / fps
    stab = GestureStabilizer(GestureConfig())
    frames = [Gesture.FIVE] * 60
    frames[at] = other
    stable = set()
    for i, g in enumerate(frames):
        s = stab.update(est(g, 1.0 if g is other else 0.95), i * dt)
        if i > at - 1:
            stable.add(s.gesture)
    assert stable == {Gesture.FIVE}


def test_a_lost_single_frame_keeps_the_gesture_too() -> None:
    stab = GestureStabilizer(GestureConfig())
    feed(stab, Gesture.TWO, 0.0, 30, 1 / 30)
    s = stab.update(None, 30 / 30)
    assert s.gesture is Gesture.TWO
    assert s.hand_present
    s = stab.update(est(Gesture.TWO), 31 / 30)
    assert s.gesture is Gesture.TWO


def test_hysteresis_keeps_a_gesture_between_the_thresholds() -> None:
    cfg = GestureConfig(min_confidence=0.7, leave_confidence=0.45)
    stab = GestureStabilizer(cfg)
    feed(stab, Gesture.ONE, 0.0, 30, 1 / 30)
    s = feed(stab, Gesture.ONE, 1.0, 60, 1 / 30, p=0.55)
    assert s.gesture is Gesture.ONE
    fresh = GestureStabilizer(cfg)
    s = feed(fresh, Gesture.ONE, 0.0, 60, 1 / 30, p=0.55)
    assert s.gesture is Gesture.NONE
    s = feed(stab, Gesture.ONE, 3.0, 60, 1 / 30, p=0.3)
    assert s.gesture is Gesture.NONE


def test_switching_gestures_passes_the_enter_threshold() -> None:
    stab = GestureStabilizer(GestureConfig())
    feed(stab, Gesture.TWO, 0.0, 30, 1 / 30)
    s = feed(stab, Gesture.THREE, 1.0, 30, 1 / 30)
    assert s.gesture is Gesture.THREE
    assert s.held_s < 1.0


def test_losing_the_hand_resets_to_no_hand() -> None:
    cfg = GestureConfig(hand_lost_s=0.2)
    stab = GestureStabilizer(cfg)
    feed(stab, Gesture.OKAY, 0.0, 30, 1 / 30)
    s = stab.update(None, 1.5)
    assert s.gesture is Gesture.NONE
    assert not s.hand_present
    assert s.confidence == 0.0
    assert stab.probabilities is None
    s = stab.update(est(Gesture.OKAY), 1.6)
    assert s.hand_present
    assert s.gesture is Gesture.NONE


def test_smoothing_does_not_depend_on_the_frame_rate() -> None:
    results = []
    for fps in (10.0, 100.0):
        stab = GestureStabilizer(GestureConfig(smoothing_s=0.3))
        feed(stab, Gesture.FIVE, 0.0, int(fps) + 1, 1 / fps)
        feed(stab, Gesture.FOUR, 1.0 + 1 / fps, int(0.2 * fps), 1 / fps)
        assert stab.probabilities is not None
        results.append(stab.probabilities[GESTURES.index(Gesture.FOUR)])
    assert results[0] == pytest.approx(results[1], abs=0.05)


def test_time_going_backwards_and_bad_thresholds_are_errors() -> None:
    stab = GestureStabilizer(GestureConfig())
    stab.update(est(Gesture.ONE), 1.0)
    with pytest.raises(InputDataError, match="backwards"):
        stab.update(est(Gesture.ONE), 0.5)
    with pytest.raises(ConfigError, match="leave_confidence"):
        GestureStabilizer(GestureConfig(min_confidence=0.5, leave_confidence=0.6))
