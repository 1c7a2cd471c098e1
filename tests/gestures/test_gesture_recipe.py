"""The training recipe: augmentation of real hands, label screening, reproducible training."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.errors import InputDataError
from swarmpaint.gestures import training
from swarmpaint.gestures.features import N_FEATURES, ORIENTATION, canonical_frame, features
from swarmpaint.gestures.synthetic import SyntheticHand
from swarmpaint.gestures.types import Gesture

INVARIANT = np.setdiff1d(np.arange(N_FEATURES), np.arange(N_FEATURES)[ORIENTATION])
HANDS = training.synthetic_hands(20, seed=3, n_people=8).landmarks[..., :2]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_pure_roll_keeps_every_rotation_invariant_feature(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rolled = training.augment(HANDS, rng, max_log_aspect=0.0, jitter=0.0)
    np.testing.assert_allclose(
        features(rolled)[:, INVARIANT], features(HANDS)[:, INVARIANT], atol=1e-9
    )


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_pure_stretch_scales_x_alone_within_the_aspect_range(seed: int) -> None:
    rng = np.random.default_rng(seed)
    out = training.augment(HANDS, rng, max_roll_rad=0.0, jitter=0.0)
    rel = HANDS - HANDS[:, :1]
    np.testing.assert_allclose(out[..., 1], rel[..., 1], atol=1e-12)
    ratio = out[:, 8, 0] / rel[:, 8, 0]
    assert np.all(np.abs(np.log(ratio)) <= training.MAX_LOG_ASPECT + 1e-9)
    assert np.ptp(np.log(ratio)) > 0.3  # a range of aspects, not one


def test_screening_drops_thumb_out_twos_and_fours_and_thumb_in_fives() -> None:
    gen = SyntheticHand(n_people=16, seed=11)
    rng = np.random.default_rng(5)

    def sample(g: Gesture) -> np.ndarray:
        return gen.sample(g, rng, 400)[..., :2]

    def kept(hands: np.ndarray, label: str) -> float:
        data = training.LabelledHands(hands, np.full(len(hands), label), np.zeros(len(hands), int))
        return len(training.screen(data).labels) / len(hands)

    assert kept(sample(Gesture.TWO), "two") > 0.9
    assert kept(sample(Gesture.FOUR), "four") > 0.95
    assert kept(sample(Gesture.FIVE), "five") > 0.9
    assert kept(sample(Gesture.FIVE), "four") < 0.2  # a thumb-out "four" is a five
    # a thumb-in "five" is a four; a thumb along the palm's side lies between the bounds, kept
    assert kept(sample(Gesture.FOUR), "five") < 0.4
    one = sample(Gesture.ONE)
    assert kept(one, "one") == 1.0  # other classes are not screened


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_thumb_swap_moves_the_thumb_tip_alone_and_keeps_the_hand_where_it_was(seed: int) -> None:
    rng = np.random.default_rng(seed)
    hands = training.augment(HANDS, rng)  # rolled and stretched: any image orientation
    target = rng.uniform(-0.3, 1.1, len(hands))
    before, up, mirror = canonical_frame(hands)
    after, up_after, mirror_after = canonical_frame(training.thumb_swap(hands, target))
    np.testing.assert_allclose(up_after, up, atol=1e-9)
    np.testing.assert_array_equal(mirror_after, mirror)
    others = np.r_[0:2, 5:21]
    np.testing.assert_allclose(after[:, others], before[:, others], atol=1e-9)
    bones = np.diff(before[:, 1:5], axis=1), np.diff(after[:, 1:5], axis=1)
    np.testing.assert_allclose(*(np.linalg.norm(b, axis=-1) for b in bones), atol=1e-9)
    reach = np.linalg.norm(before[:, 4] - before[:, 1], axis=-1)
    reachable = np.abs(target - before[:, 1, 0]) <= reach
    np.testing.assert_allclose(after[reachable, 4, 0], target[reachable], atol=1e-9)


def test_thumb_swapped_hands_carry_the_label_the_gesture_table_gives_them() -> None:
    """Horns with the thumb out are "I love you" (none), four with the thumb out is five, five
    with it folded is four, two with it out is three: each swapped copy has its thumb in the
    swap's range and its new label; screening keeps it under the new label and drops it under
    the old one (horns: from 0.5 palm units, short of the screening bound, see THUMB_SWAPS)."""
    gen = SyntheticHand(n_people=8, seed=2)
    rng = np.random.default_rng(3)
    shown = (Gesture.ROCK, Gesture.FOUR, Gesture.FIVE, Gesture.TWO)
    hands = {g: gen.sample(g, rng, 60)[..., :2] for g in shown}
    labels = np.concatenate([np.full(60, g.value) for g in hands])
    real = training.LabelledHands(
        np.concatenate(list(hands.values())), labels, np.arange(len(labels))
    )
    recipe = training.Recipe(synthetic_per_class=0, real_copies=0, real_class_min=0)
    data = training._recipe_data(recipe, 1, real, 0)
    swapped = data.take(np.arange(len(data.labels)) >= len(labels))
    assert len(np.unique(swapped.person)) == len(swapped.person) > 0.8 * len(labels)
    old = labels[swapped.person]
    ranges = {label: (new, span) for label, _, new, span in training.THUMB_SWAPS}
    assert [ranges[o][0] for o in old] == swapped.labels.tolist()
    thumb_x = canonical_frame(swapped.landmarks)[0][:, 4, 0]
    for label in ("rock", "four", "five", "two"):
        (lo, hi), moved = ranges[label][1], old == label
        assert np.all((thumb_x[moved] >= lo - 1e-9) & (thumb_x[moved] <= hi + 1e-9)), label
        kept = training.screen(swapped.take(moved))
        assert len(kept.labels) == moved.sum(), label
        as_old = training.LabelledHands(swapped.landmarks[moved], old[moved], swapped.person[moved])
        dropped = moved.sum() - len(training.screen(as_old).labels)
        assert dropped == moved.sum() or (label == "rock" and dropped > 0.5 * moved.sum())


def test_the_recipe_is_reproducible_and_makes_an_ensemble() -> None:
    real = training.synthetic_hands(15, seed=21, n_people=4)
    recipe = training.Recipe(
        synthetic_per_class=20, synthetic_people=4, epochs=3, rounds=2, hidden=(16,), members=2
    )
    a = training.train_recipe(recipe, real)
    b = training.train_recipe(recipe, real)
    assert len(a.networks_) == 2
    assert a.min_confidence == recipe.min_confidence
    X = features(HANDS[:10])
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))
    other = training.train_recipe(training.Recipe(**{**recipe.__dict__, "seed": 9}), real)
    assert not np.allclose(other.predict_proba(X), a.predict_proba(X))


def test_the_recipe_refuses_to_train_on_nothing() -> None:
    with pytest.raises(InputDataError, match="nothing to train on"):
        training.train_recipe(training.Recipe(synthetic_per_class=0), None)


def test_hands_of_a_convention_get_copies_up_to_their_own_minimum() -> None:
    """5 "I love you" hands (labelled none) among 40 other hands: copied up to 40, whatever
    the class minimum; the others are not."""
    base = training.synthetic_hands(5, seed=4, n_people=2)
    person = np.where(np.arange(len(base.labels)) < 5, 7, 0)
    conventions = np.where(person == 7, "ily", "").astype(np.str_)
    labels = np.where(person == 7, "none", base.labels)
    real = training.LabelledHands(base.landmarks[..., :2], labels, person, conventions)
    recipe = training.Recipe(
        synthetic_per_class=0,
        real_copies=0,
        real_class_min=0,
        real_convention_min=40,
        thumb_swaps=0,
    )
    data = training._recipe_data(recipe, 1, real, 0)
    assert np.sum(data.person == 7) == 40
    assert np.sum(data.person == 0) == np.sum(person == 0)
    assert set(data.labels[data.person == 7].tolist()) == {"none"}
    without = training._recipe_data(
        recipe, 1, training.LabelledHands(real.landmarks, labels, person), 0
    )
    assert len(without.labels) == len(labels)  # no conventions given: no copies


def test_merging_keeps_the_conventions_of_the_sets_that_have_them() -> None:
    """``gestures train --real DIR --data CSV`` merges the corpus with the user's hands: the
    corpus's I-love-you hands must still get their copies."""
    real = training.synthetic_hands(1, seed=5, n_people=1)
    marked = training.LabelledHands(
        real.landmarks, real.labels, real.person, np.full(len(real.labels), "ily")
    )
    merged = training.merge(marked, real)
    assert merged.conventions.tolist() == ["ily"] * len(real.labels) + [""] * len(real.labels)
    assert training.merge(real, real).conventions is None
