"""Leave-one-source-out: no fold sees its source, figures and the threshold from the numbers."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swarmpaint.experiments.loso import (
    CALIBRATION_ROWS,
    LosoResult,
    calibrated,
    calibration_rows,
    choose_threshold,
    format_calibrated,
    format_summary,
    leave_one_source_out,
    predict,
    real_ways,
    summary,
    threshold_left_out,
)
from swarmpaint.gestures import training
from swarmpaint.gestures.calibration import WAYS
from swarmpaint.gestures.classifier import load_default
from swarmpaint.gestures.features import canonical_frame, features
from swarmpaint.gestures.realdata import RealHands, load_real_hands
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


def test_a_threshold_chosen_without_a_source_is_scored_on_that_source() -> None:
    """Source a's `none` hand needs 0.75 to be rejected, b's only 0.65. Chosen on b alone, a's
    threshold lets its `none` hand through; chosen on a alone, b's rejects b's unsure one. The
    threshold chosen on both rejects every `none` hand: the optimistic figure."""
    none = GESTURES.index(Gesture.NONE)
    rows = np.zeros((4, len(GESTURES)))
    rows[0, [0, none]] = [0.72, 0.28]  # a: none, accepted as one below 0.75
    rows[1, 0] = 1.0  # a: one, right at any threshold
    rows[2, [0, none]] = [0.62, 0.38]  # b: none, accepted as one below 0.65
    rows[3, [0, none]] = [0.70, 0.30]  # b: one, rejected at 0.75
    result = _hand_made(rows.tolist(), ["none", "one", "none", "one"], [0, 0, 1, 1])
    assert choose_threshold(result, max_none_accepted=0.0) == pytest.approx(0.75)
    left = threshold_left_out(result, max_none_accepted=0.0)
    assert left["thresholds"] == pytest.approx([0.65, 0.75])
    assert left["none_accepted_rate"] == pytest.approx(1 / 2)
    assert left["mean_accuracy"] == pytest.approx(1 / 2)
    assert summary(result, 0.75)["pooled"]["none_accepted_rate"] == 0.0
    # where no threshold keeps the others' none hands out, the highest is used
    rows[2, [0, none]] = [0.99, 0.01]
    sure = _hand_made(rows.tolist(), ["none", "one", "none", "one"], [0, 0, 1, 1])
    assert threshold_left_out(sure, max_none_accepted=0.0)["thresholds"][0] == pytest.approx(0.95)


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


def test_calibration_takes_the_first_fifth_of_each_gesture_up_to_three_seconds() -> None:
    labels = np.array(["one"] * 1000 + ["two"] * 40 + ["okay"] * 29 + ["one"] * 5)
    take = calibration_rows(labels)
    one = np.flatnonzero(labels == "one")
    assert np.flatnonzero(take & (labels == "one")).tolist() == one[:CALIBRATION_ROWS].tolist()
    assert np.flatnonzero(take & (labels == "two")).tolist() == list(range(1000, 1008))
    assert not take[labels == "okay"].any()  # a fifth of 29 is fewer than a calibration needs
    # each way of showing three is a recording of its own
    three = np.array(["three"] * 100)
    ways = np.array(["index + middle + ring"] * 60 + ["thumb + index + middle"] * 40)
    assert np.flatnonzero(calibration_rows(three, ways)).tolist() == [
        *range(12),
        *range(60, 68),
    ]
    hands = training.LabelledHands(
        np.zeros((4, 21, 2)),
        np.array(["three", "three", "none", "two"]),
        np.zeros(4, int),
        np.array(["three_tim", "", "ily", ""]),
    )
    assert real_ways(hands).tolist() == [*WAYS[Gesture.THREE][::-1], "", ""]


@pytest.mark.fixtures
def test_calibrated_figures_score_the_rows_after_the_calibration(real_hands_dir: Path) -> None:
    """One real person twice: as recorded, and as someone who showed two for four and four
    for two while the calibration recorded, then flew the right way. Their calibration looks
    better on its own held-back hands and is accepted; the later rows show the harm."""
    real = load_real_hands(real_hands_dir)
    person = real.source(real.sources.index("BubuPenguin__OpenCV-Workshop"))
    take = calibration_rows(person.labels)
    two, four = (np.flatnonzero(take & (person.labels == g)) for g in ("two", "four"))
    k = min(len(two), len(four))
    landmarks = person.landmarks.copy()
    landmarks[two[:k]], landmarks[four[:k]] = person.landmarks[four[:k]], person.landmarks[two[:k]]
    labels = person.labels
    changed = training.LabelledHands(landmarks, labels, np.ones(len(labels), int))
    people = training.merge(person, changed)
    model = load_default()
    both = RealHands(replace(people, person=np.repeat([0, 1], len(labels))), ("as is", "changed"))
    c = calibrated(
        LosoResult(both, np.zeros((len(both.hands.labels), len(GESTURES))), (model,) * 2), 0.7
    )
    as_is, swapped = c["sources"]
    assert as_is["calibration_rows"] == int(take.sum())
    assert as_is["calibration_rows"] + as_is["n"] == len(labels)
    later = person.take(~take)
    first = predict(model.probabilities(features(later.landmarks)), 0.7)
    assert as_is["before"] == swapped["before"] == pytest.approx(np.mean(first == later.labels))
    for r in c["sources"]:
        if r["verdict"] != "accepted":
            assert r["after"] == r["before"]  # a refused calibration changes nothing
    assert swapped["verdict"] == "accepted"
    assert swapped["after"] < swapped["before"] - 0.05
    assert c["after"]["recall"]["two"] < c["before"]["recall"]["two"]
    assert "changed" in format_calibrated(c)


def test_folds_of_several_networks_average_the_folds_of_their_seeds() -> None:
    """``members`` 2 from seed 5 is the mean of the one-network folds of seeds 5 and 6: what the
    bench measures with ``--members 3`` is the shipped ensemble's recipe, fold by fold."""
    real = _corpus()
    pair = leave_one_source_out(real, replace(TINY, members=2, seed=5))
    single = [leave_one_source_out(real, replace(TINY, seed=s)) for s in (5, 6)]
    assert all(len(m.networks_) == 2 for m in pair.models)
    mean = (single[0].probabilities + single[1].probabilities) / 2
    np.testing.assert_allclose(pair.probabilities, mean, atol=1e-9)
