"""The training recipe: augmentation of real hands, label screening, reproducible training."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.errors import InputDataError
from swarmpaint.gestures import training
from swarmpaint.gestures.features import N_FEATURES, ORIENTATION, features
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
        synthetic_per_class=0, real_copies=0, real_class_min=0, real_convention_min=40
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
