"""False and missed commands: the stabilizer and hold rules on streams, and the real streams."""

from __future__ import annotations

import numpy as np

from swarmpaint.config import Config
from swarmpaint.experiments import false_commands as fc
from swarmpaint.gestures.types import GESTURES, Gesture

RATE = 30.0
CFG = Config()


def _one_hot(gesture: Gesture, seconds: float) -> np.ndarray:
    p = np.zeros((round(seconds * RATE), len(GESTURES)))
    p[:, GESTURES.index(gesture)] = 1.0
    return p


def test_a_held_gesture_fires_and_a_flash_does_not() -> None:
    flash = np.concatenate([_one_hot(Gesture.NONE, 1), _one_hot(Gesture.ONE, 0.1)])
    stream = np.concatenate([flash, _one_hot(Gesture.NONE, 1)])
    assert fc.false_commands(fc.stable_holds(stream, CFG, RATE), CFG) == 0
    held = np.concatenate([_one_hot(Gesture.NONE, 1), _one_hot(Gesture.TWO, 1.0)])
    holds = fc.stable_holds(held, CFG, RATE)
    assert [h.gesture for h in holds] == [Gesture.NONE, Gesture.TWO]
    assert 0.7 < holds[1].duration_s <= 1.0  # stable after the smoothing and confirmation
    assert fc.false_commands(holds, CFG) == 1
    assert fc.false_commands(holds, CFG, meant=Gesture.TWO) == 0


def test_landing_needs_the_longest_thumbs_up_hold() -> None:
    shortest, longest = fc.hold_times_s(CFG)[Gesture.THUMBS_UP]
    assert (shortest, longest) == (CFG.gestures.hold_s, CFG.gestures.land_hold_s)
    for seconds, fired in ((longest + 0.5, True), (longest - 0.3, False)):
        holds = fc.stable_holds(_one_hot(Gesture.THUMBS_UP, seconds), CFG, RATE)
        assert fc.fired(holds, CFG, Gesture.THUMBS_UP) is fired


def test_held_streams_walk_the_recording_in_order() -> None:
    rows = np.arange(7.0)[:, None, None] * np.ones((1, 21, 2))
    stream = fc.held_stream(rows, np.random.default_rng(1), 2.0)
    assert len(stream) == 60
    steps = np.abs(np.diff(stream[:, 0, 0]))
    assert set(steps.tolist()) <= {0.0, 1.0}  # consecutive rows, turning at the ends


def test_none_streams_are_real_rows_joined_by_transitions() -> None:
    rng = np.random.default_rng(2)
    none = rng.normal(size=(40, 21, 2))
    passing = rng.normal(size=(5, 21, 2)) + 10.0
    stream = fc.none_stream(none, passing, rng, 20.0)
    assert len(stream) >= 20 * RATE
    is_none = np.array([np.any(np.all(f == none, axis=(1, 2))) for f in stream])
    assert is_none.mean() > 0.8
    assert not is_none.all()  # transitions pass towards the other shapes
    assert stream.max() > 5.0


def test_stream_figures_count_real_misses_and_false_commands() -> None:
    """A classifier that always says 'two' misses every held 'one' and fires in none streams."""
    rng = np.random.default_rng(3)
    hands = rng.normal(size=(60, 21, 2))
    labels = np.array(["none"] * 30 + ["one"] * 30)

    def always_two(lm: np.ndarray) -> np.ndarray:
        return _one_hot(Gesture.TWO, len(lm) / RATE)

    figures = fc.stream_figures([(always_two, hands, labels)], CFG, none_s=10.0, held_per_class=3)
    assert figures.held_streams == 3
    assert figures.missed == 3
    assert figures.wrong_in_held == 3
    assert figures.false_commands == 1
    assert figures.false_by_source == (1,)
    assert figures.none_minutes >= 10.0 / 60.0


def test_the_switch_delay_is_the_smoothing_plus_the_confirmation() -> None:
    """From none to a certain 'one': stable once the smoothed probability passes min_confidence
    (1 - exp(-t / smoothing_s) = c after ln(1 / (1 - c)) smoothing_s) and two updates confirm it."""
    for threshold in (0.7, CFG.gestures.min_confidence):
        for smoothing_s in (0.15, 0.35):
            cfg = CFG.replace("gestures", smoothing_s=smoothing_s, min_confidence=threshold)
            delay_s = fc.switch_delay_s(cfg)
            rise_s = smoothing_s * np.log(1 / (1 - threshold))
            assert rise_s <= delay_s <= rise_s + 0.1
    assert fc.switch_delay_s(CFG.replace("gestures", min_confidence=1.0)) == float("inf")
