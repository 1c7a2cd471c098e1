"""The shipped classifier on real landmarks, safe model files, estimator API, train/eval round trip."""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.config import GestureConfig
from swarmpaint.errors import InputDataError, ModelError
from swarmpaint.experiments.bench_gestures import (
    expected_keypoint_hands,
    fixture_hands,
    video_hands,
)
from swarmpaint.gestures import training
from swarmpaint.gestures.classifier import GestureClassifier, classify, load_default
from swarmpaint.gestures.features import features
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import GESTURES, Gesture
from swarmpaint.perception.types import Handedness, HandObservation


@pytest.fixture(scope="module")
def small_model() -> GestureClassifier:
    data = training.synthetic_hands(120, seed=11, n_people=12)
    model = GestureClassifier(hidden_layer_sizes=(32,), max_iter=25, random_state=0)
    return training.train(data, model)


@pytest.mark.fixtures
def test_shipped_model_names_every_golden_fixture(fixtures_dir: Path) -> None:
    model = load_default()
    rows = fixture_hands(fixtures_dir)
    assert len(rows) == 10
    for name, lm, want in rows:
        got = model.predict(features(lm))[0]
        assert got == want.value, f"{name}: expected {want.value}, got {got}"


@pytest.mark.fixtures
def test_shipped_model_sees_five_in_both_hands_of_hands_jpg(fixtures_dir: Path) -> None:
    got = load_default().predict(features(expected_keypoint_hands(fixtures_dir)))
    assert list(got) == ["five", "five"]


@pytest.mark.fixtures
def test_sign_language_video_rarely_looks_like_a_command(fixtures_dir: Path) -> None:
    """Unlabelled ASL signs: most frames are no command gesture (a sanity check for ``none``)."""
    got = load_default().predict(features(video_hands(fixtures_dir)))
    assert np.mean(got != "none") < 0.3


@pytest.mark.fixtures
def test_sign_language_video_holds_nothing_but_its_index_up_letters(fixtures_dir: Path) -> None:
    """Through the real stabilizer and hold rules, the only holds long enough for a command are
    the video's two index-up letters: "K" (index up, the middle finger held out forwards under
    it), held as one, and "D" (SwarmPaint's "one" shape), held as one or, by an earlier model,
    as rock for less than a mode change's hold (it could only answer a pending shape
    suggestion, whose hold is the shortest)."""
    from swarmpaint.config import Config
    from swarmpaint.experiments import false_commands as fc
    from swarmpaint.experiments.bench_gestures import ASL_VIDEO_FPS

    probs = load_default().probabilities(features(video_hands(fixtures_dir)))
    holds = fc.stable_holds(probs, Config(), ASL_VIDEO_FPS)
    times = fc.hold_times_s(Config())
    fired = [h for h in holds if h.gesture in times and h.duration_s >= times[h.gesture][0]]
    assert len(fired) <= 2
    assert fired[0].gesture is Gesture.ONE
    for hold in fired[1:]:
        assert hold.gesture is Gesture.ONE or hold.duration_s < Config().gestures.hold_s


@pytest.mark.fixtures
def test_shipped_model_was_trained_on_every_real_source(real_hands_dir: Path) -> None:
    from swarmpaint.gestures.realdata import load_real_hands

    info = load_default().metadata_
    assert info["real_sources"] == list(load_real_hands(real_hands_dir).sources)
    assert info["recipe"]["members"] == len(load_default().networks_)


def test_shipped_model_rejects_at_the_configured_threshold() -> None:
    """The model file, the recipe that rebuilds it and the live configuration agree on the
    rejection threshold, so the bench, `gestures eval` and a session reject the same hands."""
    threshold = GestureConfig().min_confidence
    assert load_default().min_confidence == threshold
    assert load_default().metadata_["recipe"]["min_confidence"] == threshold
    assert training.Recipe().min_confidence == threshold


def test_shipped_model_on_scripted_poses() -> None:
    for g in GESTURES:
        for roll in (-0.5, 0.0, 0.5):
            lm = pose_landmarks(g, (320, 240), 110.0, roll, seed=4)
            obs = HandObservation(lm, Handedness.RIGHT, 640, 480, 0.0)
            assert classify(obs).gesture is g, (g, roll)


def test_rejection_threshold_turns_unsure_hands_into_none() -> None:
    model = load_default()
    lm = pose_landmarks(Gesture.TWO, (320, 240), 110.0, seed=1)
    obs = HandObservation(lm, Handedness.RIGHT, 640, 480, 0.0)
    sure = classify(obs, GestureConfig(min_confidence=0.5))
    assert sure.gesture is Gesture.TWO
    assert sure.probabilities.shape == (len(GESTURES),)
    assert sure.probabilities.sum() == pytest.approx(1.0)
    strict = model.classify(obs, min_confidence=1.01)
    assert strict.gesture is Gesture.NONE
    assert strict.confidence == pytest.approx(sure.confidence)


def test_a_model_giving_nan_probabilities_predicts_none_not_the_first_class() -> None:
    """A scale of 1e-320 (finite, positive) overflows into NaN probabilities, whose argmax is
    class 0: `gestures eval` reported such a model 100 % right on hands of `one`."""
    import copy
    import dataclasses
    import warnings

    model = copy.deepcopy(load_default())
    model.networks_ = [
        dataclasses.replace(net, scale=np.full_like(net.scale, 1e-320)) for net in model.networks_
    ]
    X = features(pose_landmarks(Gesture.ONE, (320, 240), 110.0, seed=1)[None])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert not np.isfinite(model.predict_proba(X)).all()
        assert model.predict(X).tolist() == ["none"]


def test_estimator_api_and_save_load_round_trip(
    small_model: GestureClassifier, tmp_path: Path
) -> None:
    held_out = training.synthetic_hands(40, seed=training.TEST_SEED, n_people=12)
    X = features(held_out.landmarks)
    assert list(small_model.classes_) == [g.value for g in GESTURES]
    proba = small_model.predict_proba(X)
    assert proba.shape == (len(X), 9)
    assert_allclose(proba.sum(axis=1), 1.0)
    assert small_model.score(X, held_out.labels) > 0.7
    path = small_model.save(tmp_path / "m.npz")
    loaded = GestureClassifier.load(path)
    assert_allclose(loaded.predict_proba(X), proba, atol=1e-5)
    assert list(loaded.predict(X)) == list(small_model.predict(X))
    result = training.evaluate(loaded, held_out)
    assert result["accuracy"] == pytest.approx(loaded.score(X, held_out.labels))
    assert np.sum(result["confusion"]) == len(X)


def test_metrics_count_none_accepted_as_a_command() -> None:
    truth = np.array(["none", "none", "none", "none", "one", "two"])
    pred = np.array(["none", "one", "none", "none", "one", "none"])
    result = training.metrics(truth, pred)
    assert result["none_accepted_rate"] == pytest.approx(0.25)
    assert result["accuracy"] == pytest.approx(4 / 6)
    assert result["recall"]["two"] == 0.0
    assert result["precision"]["one"] == pytest.approx(0.5)


def test_a_pickle_is_never_loaded(tmp_path: Path) -> None:
    path = tmp_path / "evil.npz"
    path.write_bytes(pickle.dumps({"w0": np.zeros(3)}))
    with pytest.raises(ModelError, match="not a SwarmPaint gesture model") as info:
        GestureClassifier.load(path)
    assert "not an .npz file" in str(info.value)
    assert "allow_pickle" not in str(info.value)


def test_a_folder_or_a_missing_file_is_named_as_such(tmp_path: Path) -> None:
    """Not with "train one with `swarmpaint gestures train`": the path is what to fix."""
    with pytest.raises(ModelError, match=r"is a directory, not a file$"):
        GestureClassifier.load(tmp_path)
    with pytest.raises(ModelError, match=r"absent.npz does not exist$"):
        GestureClassifier.load(tmp_path / "absent.npz")


def test_object_arrays_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "objects.npz"
    np.savez(path, meta=np.array([{"format": "x"}], dtype=object))
    with pytest.raises(ModelError, match="holds Python objects") as info:
        GestureClassifier.load(path)
    assert "allow_pickle" not in str(info.value)


def test_wrong_shapes_and_missing_arrays_are_refused(
    small_model: GestureClassifier, tmp_path: Path
) -> None:
    good = small_model.save(tmp_path / "good.npz")
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    bad = dict(arrays, k0_w0=arrays["k0_w0"][:-1])
    np.savez(tmp_path / "shape.npz", **bad)
    with pytest.raises(ModelError, match="layer 0"):
        GestureClassifier.load(tmp_path / "shape.npz")
    del arrays["k0_b1"]
    np.savez(tmp_path / "missing.npz", **arrays)
    with pytest.raises(ModelError, match="do not match"):
        GestureClassifier.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ModelError):
        GestureClassifier.load(tmp_path / "junk.npz")


def _legacy_file(model: GestureClassifier, path: Path) -> Path:
    """``model`` (one network) written in format 1: arrays mean, scale, w<i>, b<i>."""
    net = model.networks_[0]
    meta = {
        "format": "swarmpaint-gesture-mlp",
        "format_version": 1,
        "feature_version": 1,
        "classes": list(model.classes_),
        "n_layers": len(net.coefs),
        "min_confidence": 0.7,
    }
    arrays: dict[str, Any] = {"mean": net.mean, "scale": net.scale}
    for i, (w, b) in enumerate(zip(net.coefs, net.intercepts, strict=True)):
        arrays[f"w{i}"], arrays[f"b{i}"] = w.astype(np.float32), b.astype(np.float32)
    raw = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, meta=raw, **arrays)
    return path


def test_single_network_files_of_format_1_still_load(
    small_model: GestureClassifier, tmp_path: Path
) -> None:
    X = features(training.synthetic_hands(10, seed=5, n_people=3).landmarks)
    loaded = GestureClassifier.load(_legacy_file(small_model, tmp_path / "v1.npz"))
    assert len(loaded.networks_) == 1
    assert_allclose(loaded.predict_proba(X), small_model.predict_proba(X), atol=1e-5)


@pytest.fixture(scope="module")
def other_model() -> GestureClassifier:
    data = training.synthetic_hands(120, seed=12, n_people=12)
    model = GestureClassifier(hidden_layer_sizes=(24, 16), max_iter=20, random_state=1)
    return training.train(data, model)


def test_ensemble_averages_member_probabilities_and_round_trips(
    small_model: GestureClassifier, other_model: GestureClassifier, tmp_path: Path
) -> None:
    X = features(training.synthetic_hands(30, seed=training.TEST_SEED, n_people=5).landmarks)
    both = GestureClassifier.ensemble([small_model, other_model])
    p1, p2 = small_model.predict_proba(X), other_model.predict_proba(X)
    assert not np.allclose(p1, p2, atol=1e-3)
    assert_allclose(both.predict_proba(X), (p1 + p2) / 2)
    assert len(both.metadata_["members"]) == 2
    loaded = GestureClassifier.load(both.save(tmp_path / "ens.npz"))
    assert [len(n.coefs) for n in loaded.networks_] == [2, 3]
    assert_allclose(loaded.predict_proba(X), both.predict_proba(X), atol=1e-5)
    half = GestureClassifier.load(both.save(tmp_path / "half.npz", weights_dtype="float16"))
    assert_allclose(half.predict_proba(X), both.predict_proba(X), atol=0.02)
    with np.load(tmp_path / "half.npz") as npz:
        assert npz["k1_w2"].dtype == np.float16
    assert (tmp_path / "half.npz").stat().st_size < (tmp_path / "ens.npz").stat().st_size


def test_ensemble_members_must_share_their_classes(small_model: GestureClassifier) -> None:
    data = training.synthetic_hands(10, seed=2, n_people=3)
    keep = data.labels != "rock"
    fewer = GestureClassifier(hidden_layer_sizes=(8,), max_iter=2).fit(
        features(data.landmarks[keep]), data.labels[keep]
    )
    with pytest.raises(ModelError, match="disagree on classes"):
        GestureClassifier.ensemble([small_model, fewer])
    with pytest.raises(ModelError, match="at least one"):
        GestureClassifier.ensemble([])


def test_network_counts_and_layer_lists_are_validated(
    small_model: GestureClassifier, tmp_path: Path
) -> None:
    good = small_model.save(tmp_path / "good.npz")
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(arrays["meta"].tobytes())
    for bad_layers in (2, [], [2, "3"], [9]):
        raw = json.dumps(dict(meta, n_layers=bad_layers)).encode()
        np.savez(tmp_path / "bad.npz", **dict(arrays, meta=np.frombuffer(raw, np.uint8)))
        with pytest.raises(ModelError, match="n_layers"):
            GestureClassifier.load(tmp_path / "bad.npz")
    raw = json.dumps(dict(meta, format_version=3)).encode()
    np.savez(tmp_path / "v3.npz", **dict(arrays, meta=np.frombuffer(raw, np.uint8)))
    with pytest.raises(ModelError, match="reads 1 or 2"):
        GestureClassifier.load(tmp_path / "v3.npz")


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"min_confidence": "high"}, "min_confidence = high is not a number in 0..1"),
        ({"min_confidence": [0.8]}, "min_confidence = [0.8] is not a number in 0..1"),
        ({"min_confidence": 5}, "min_confidence = 5 is not a number in 0..1"),
        ({"min_confidence": None}, "min_confidence = None is not a number in 0..1"),
        ({"min_confidence": "drop"}, "'min_confidence'"),
        ({"classes": "twice"}, "a class is named twice"),
        ({"classes": ["one"]}, "classes ['one'] need 'none' and a command"),
        ({"classes": ["none"]}, "classes ['none'] need 'none' and a command"),
        ({"info": "abc"}, "info = abc is not an object"),
        ({"info": [1, 2]}, "info = [1, 2] is not an object"),
    ],
)
def test_hand_edited_metadata_is_one_model_error(
    small_model: GestureClassifier, tmp_path: Path, change: dict[str, object], needle: str
) -> None:
    good = small_model.save(tmp_path / "good.npz")
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(arrays["meta"].tobytes())
    if change.get("min_confidence") == "drop":
        del meta["min_confidence"]
    elif change.get("classes") == "twice":
        meta["classes"] = [meta["classes"][0]] * len(meta["classes"])
    else:
        meta.update(change)
    raw = json.dumps(meta).encode()
    np.savez(tmp_path / "bad.npz", **dict(arrays, meta=np.frombuffer(raw, np.uint8)))
    with pytest.raises(ModelError, match=re.escape(needle)):
        GestureClassifier.load(tmp_path / "bad.npz")


def test_untrained_model_says_so() -> None:
    with pytest.raises(ModelError, match="not trained"):
        GestureClassifier().predict_proba(np.zeros((1, 296)))


def test_refresh_swaps_in_fresh_training_data_at_the_scheduled_epochs() -> None:
    made: list[int] = []

    def make(k: int) -> training.LabelledHands:
        made.append(k)
        return training.synthetic_hands(20, seed=3, n_people=4, draw=k)

    refresh = training.fresh_synthetic(epochs=6, rounds=3, make=make)
    assert [refresh(e) is None for e in range(6)] == [True, True, False, True, False, True]
    assert made == [1, 2]
    first = training.synthetic_hands(20, seed=3, n_people=4)
    other = training.synthetic_hands(20, seed=3, n_people=4, draw=1)
    assert not np.allclose(first.landmarks, other.landmarks)
    assert_allclose(first.landmarks, training.synthetic_hands(20, seed=3, n_people=4).landmarks)


def test_refreshed_data_is_what_the_network_learns_from() -> None:
    """Epoch 1 on swaps the labels of two classes: the model must end up with the swapped ones."""
    data = training.synthetic_hands(60, seed=2, n_people=6)
    swap = {"one": "two", "two": "one"}
    swapped = training.LabelledHands(
        data.landmarks, np.array([swap.get(v, v) for v in data.labels]), data.person
    )
    model = GestureClassifier(hidden_layer_sizes=(32,), max_iter=30, random_state=0)
    training.train(data, model, refresh=lambda e: swapped if e == 1 else None)
    X = features(data.landmarks)
    pred = model.predict_proba(X).argmax(axis=1)
    was_one = data.labels == "one"
    assert np.mean(model.classes_[pred[was_one]] == "two") > 0.8


def test_refreshed_data_must_keep_the_classes() -> None:
    data = training.synthetic_hands(10, seed=2, n_people=3)
    keep = data.labels != "rock"
    fewer = training.LabelledHands(data.landmarks[keep], data.labels[keep], data.person[keep])
    model = GestureClassifier(hidden_layer_sizes=(8,), max_iter=3)
    with pytest.raises(InputDataError, match="refreshed data has classes"):
        training.train(data, model, refresh=lambda e: fewer)


def test_none_factor_draws_more_none_hands() -> None:
    data = training.synthetic_hands(10, seed=2, n_people=3, none_factor=2.5)
    assert np.sum(data.labels == "none") == 25
    assert np.sum(data.labels == "one") == 10
