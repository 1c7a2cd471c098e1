"""Leave-one-source-out: no fold sees its source, figures and the threshold from the numbers."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpaint.experiments.loso import (
    LosoResult,
    choose_threshold,
    format_summary,
    leave_one_source_out,
    summary,
)
from swarmpaint.gestures import training
from swarmpaint.gestures.features import canonical_frame
from swarmpaint.gestures.realdata import RealHands
from swarmpaint.gestures.synthetic import SyntheticHand
from swarmpaint.gestures.types import GESTURES, Gesture

TINY = training.Recipe(synthetic_per_class=0, epochs=3, rounds=1, hidden=(16,), real_copies=0)


def _corpus() -> RealHands:
    """Three sources; only source 2 shows rock."""
    parts = []
    for k in range(3):
        data = training.synthetic_hands(10, seed=60 + k, n_people=3)
        keep = data.labels != "rock" if k < 2 else np.ones(len(data.labels), bool)
        parts.append(
            training.LabelledHands(
                data.landmarks[keep, :, :2], data.labels[keep], np.full(keep.sum(), k)
            )
        )
    return RealHands(training.merge(*parts), ("s0", "s1", "s2"))


def test_no_fold_sees_the_source_it_scores() -> None:
    real = _corpus()
    result = leave_one_source_out(real, TINY)
    rock = GESTURES.index(Gesture.ROCK)
    assert "rock" not in result.models[2].classes_  # trained without the only rock source
    assert "rock" in result.models[0].classes_
    assert np.all(result.probabilities[real.hands.person == 2, rock] == 0.0)
    np.testing.assert_allclose(result.probabilities.sum(axis=1), 1.0, atol=1e-9)


TWO = next(
    h
    for h in SyntheticHand(n_people=2, seed=8).sample(Gesture.TWO, np.random.default_rng(1), 20)
    if canonical_frame(h[None, :, :2])[0][0, 4, 0] < 0.2
)[:, :2]
"""A V sign with the thumb folded."""


def _hand_made(
    probs: list[list[float]],
    labels: list[str],
    person: list[int],
    landmarks: np.ndarray | None = None,
) -> LosoResult:
    n = len(labels)
    lm = np.repeat(TWO[None], n, axis=0) if landmarks is None else landmarks
    hands = training.LabelledHands(lm, np.array(labels), np.array(person))
    full = np.zeros((n, len(GESTURES)))
    full[:, : len(probs[0])] = probs
    return LosoResult(RealHands(hands, ("a", "b")), full, ())


def test_summary_and_threshold_follow_the_probabilities() -> None:
    # columns: one, two, ..., none is the last; give the three none rows growing command scores
    none = GESTURES.index(Gesture.NONE)
    rows = np.zeros((5, len(GESTURES)))
    rows[0, 0] = 1.0  # one, right
    rows[1, 1] = 0.9
    rows[1, none] = 0.1  # two, right
    rows[2, [0, none]] = [0.62, 0.38]  # none accepted as one below 0.65
    rows[3, [0, none]] = [0.72, 0.28]  # none accepted as one below 0.75
    rows[4, none] = 1.0  # none, right
    result = _hand_made(rows.tolist(), ["one", "two", "none", "none", "none"], [0, 0, 1, 1, 1])
    assert choose_threshold(result, max_none_accepted=0.0) == pytest.approx(0.75)
    assert choose_threshold(result, max_none_accepted=0.34) == pytest.approx(0.65)
    rows[2, [0, none]] = [0.99, 0.01]
    sure = _hand_made(rows.tolist(), ["one", "two", "none", "none", "none"], [0, 0, 1, 1, 1])
    assert choose_threshold(sure, max_none_accepted=0.0) is None
    s = summary(result, 0.7)
    assert s["sources"][0]["accuracy"] == 1.0
    assert s["sources"][1]["accuracy"] == pytest.approx(2 / 3)
    assert s["worst_source"] == "b"
    assert s["mean_accuracy"] == pytest.approx((1 + 2 / 3) / 2)
    assert s["pooled"]["none_accepted_rate"] == pytest.approx(1 / 3)
    text = format_summary(s)
    assert "worst 66.67 % (b)" in text
    assert "none accepted as a command (pooled): 33.33 %" in text


def test_hands_whose_thumb_contradicts_their_label_are_scored_apart_as_well() -> None:
    """A source's "two" shown with the thumb out (three by the gesture table) and read as
    three counts as wrong in the main figures, and is left out of the thumb-agrees ones."""
    out = training.thumb_swap(TWO[None], np.array([0.9]))[0]
    landmarks = np.stack([TWO, out, TWO, TWO])
    two, three = GESTURES.index(Gesture.TWO), GESTURES.index(Gesture.THREE)
    rows = np.zeros((4, len(GESTURES)))
    rows[[0, 2, 3], two] = 1.0
    rows[1, three] = 1.0
    s = summary(_hand_made(rows.tolist(), ["two"] * 4, [0, 0, 1, 1], landmarks), 0.7)
    assert s["sources"][0]["accuracy"] == 0.5
    agrees = s["thumb_agrees"]
    assert (agrees["n"], agrees["left_out"]) == (3, 1)
    assert agrees["mean_accuracy"] == agrees["worst_accuracy"] == 1.0
    assert agrees["recall"]["two"] == 1.0
    assert "on the 3 hands whose thumb agrees with their label (1 left out)" in format_summary(s)
