"""``swarmpaint gestures train|eval|classify`` and ``bench gestures`` end to end (small and fast)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from swarmpaint.app.cli import main
from swarmpaint.config import Config
from swarmpaint.experiments.bench_gestures import format_text
from swarmpaint.experiments.loso import format_summary, predict
from swarmpaint.gestures import training
from swarmpaint.gestures.classifier import load_default
from swarmpaint.gestures.csvio import write_csv
from swarmpaint.gestures.features import features


def test_train_then_eval_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = training.synthetic_hands(30, seed=5, n_people=6)
    csv = write_csv(tmp_path / "mine.csv", data.landmarks, list(data.labels))
    model, report = tmp_path / "m.npz", tmp_path / "report"
    argv = ["gestures", "train", "--data", str(csv), "--synthetic", "60", "--people", "8"]
    argv += ["--test", "20", "--epochs", "8", "--hidden", "24", "--out", str(model)]
    assert main([*argv, "--report", str(report)]) == 0
    out = capsys.readouterr().out
    assert "held-out synthetic people" in out
    assert "held-out last 20 % of the CSV hands" in out
    assert {p.name for p in report.iterdir()} == {"report.txt", "report.json", "confusion.png"}
    saved = json.loads((report / "report.json").read_text())
    assert np.sum(saved["confusion"]) == 9 * 20
    assert main(["gestures", "eval", "--data", str(csv), "--model", str(model), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n"] == 9 * 30
    assert 0.0 <= result["accuracy"] <= 1.0
    assert set(result["precision"]) == set(result["classes"])
    assert 0.0 <= result["none_accepted_rate"] <= 1.0


def test_eval_rejects_a_bad_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = write_csv(
        tmp_path / "a.csv", np.random.default_rng(0).uniform(size=(2, 21, 3)), ["one", "two"]
    )
    (tmp_path / "bad.npz").write_bytes(b"junk")
    assert main(["gestures", "eval", "--data", str(csv), "--model", str(tmp_path / "bad.npz")]) == 2
    assert "not a SwarmPaint gesture model" in capsys.readouterr().err


@pytest.mark.fixtures
@pytest.mark.parametrize(
    ("photo", "expected"),
    [
        ("hand_thumb_up.jpg", ("thumbs_up", 1)),
        ("thumbs-up_960px.jpg", ("thumbs_up", 1)),
        ("hand_landmarker_test_image.jpg", ("thumbs_up", 1)),
        ("hands.jpg", ("five", 2)),
    ],
)
def test_classify_real_photos(
    fixtures_dir: Path,
    hand_model_path: Path,
    photo: str,
    expected: tuple[str, int],
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Every hand MediaPipe finds gets the photo's gesture (thumbs-up photos: at least one)."""
    argv = ["gestures", "classify", "--image", str(fixtures_dir / "photos" / photo)]
    assert main([*argv, "--hand-model", str(hand_model_path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    gesture, min_hands = expected
    assert len(result["hands"]) >= min_hands
    assert [h["gesture"] for h in result["hands"]] == [gesture] * len(result["hands"])
    assert all(len(h["landmarks_px"]) == 21 for h in result["hands"])


def test_train_an_ensemble_and_combine_model_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from swarmpaint.gestures.classifier import GestureClassifier

    argv = ["gestures", "train", "--synthetic", "30", "--people", "6", "--test", "10"]
    argv += ["--epochs", "4", "--hidden", "16", "--rounds", "2"]
    ens = tmp_path / "ens.npz"
    assert main([*argv, "--members", "2", "--weights-dtype", "float16", "--out", str(ens)]) == 0
    model = GestureClassifier.load(ens)
    assert len(model.networks_) == 2
    assert model.networks_[0].coefs[0].shape == (296, 16)
    assert model.metadata_["recipe"]["seed"] == 1
    assert model.metadata_["recipe"]["members"] == 2
    assert not np.allclose(model.networks_[0].coefs[0], model.networks_[1].coefs[0])
    single = tmp_path / "one.npz"
    assert main([*argv, "--seed", "7", "--members", "1", "--out", str(single)]) == 0
    combined = tmp_path / "combined.npz"
    argv = ["gestures", "combine", "--models", str(ens), str(single), "--test", "10"]
    assert main([*argv, "--out", str(combined)]) == 0
    assert "ensemble of 3 networks" in capsys.readouterr().out
    assert len(GestureClassifier.load(combined).networks_) == 3


def _write_corpus(root: Path) -> Path:
    """A small real-hands-style corpus: three sources, one with an ``extra/`` file."""
    for k in range(3):
        data = training.synthetic_hands(12, seed=40 + k, n_people=3)
        write_csv(root / f"team{k}__hands.csv", data.landmarks[..., :2], list(data.labels))
    extra = training.synthetic_hands(6, seed=50, n_people=2)
    three = extra.landmarks[extra.labels == "three", :, :2]
    rows = "\n".join("three_tim," + ",".join(f"{v:.5f}" for v in h.ravel()) for h in three)
    (root / "extra").mkdir()
    header = ",".join(["label"] + [f"{a}{i}" for i in range(21) for a in "xy"])
    (root / "extra" / "team0__hands.extra.csv").write_text(header + "\n" + rows + "\n")
    return root


def test_train_on_a_real_corpus_records_its_sources(tmp_path: Path) -> None:
    from swarmpaint.gestures.classifier import GestureClassifier

    corpus = _write_corpus(tmp_path / "real")
    out = tmp_path / "m.npz"
    argv = ["gestures", "train", "--real", str(corpus), "--synthetic", "20", "--people", "4"]
    argv += ["--epochs", "3", "--hidden", "16", "--members", "1", "--test", "5"]
    assert main([*argv, "--out", str(out)]) == 0
    model = GestureClassifier.load(out)
    assert model.metadata_["real_sources"] == ["team0__hands", "team1__hands", "team2__hands"]
    assert model.metadata_["recipe"]["synthetic_per_class"] == 20


def test_train_refuses_a_corpus_that_is_not_a_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["gestures", "train", "--real", str(tmp_path / "missing"), "--out", "m.npz"]
    assert main(argv) == 2
    assert "is not a folder" in capsys.readouterr().err


@pytest.mark.parametrize(
    "hidden", ["4,4,4,4,4,4,4,4", "100000,100000", "5,,5", "0", "a", "1_0", "\u0663,8"]
)
def test_train_refuses_hidden_layers_no_model_can_hold(
    hidden: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Eight hidden layers made a model no command could load; 10^5 units asked for 75 GiB."""
    out = tmp_path / "m.npz"
    assert main(["gestures", "train", "--hidden", hidden, "--out", str(out)]) == 2
    assert "expected 1 to 7 layer sizes of 1 to 4096" in capsys.readouterr().err
    assert not out.exists()


def test_train_refuses_a_model_too_large_to_read_back_before_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Seven layers of 4096 trained for minutes and wrote a 364 MB model that every command
    then refused as "not a file SwarmPaint writes"."""
    out = tmp_path / "m.npz"
    argv = ["gestures", "train", "--hidden", ",".join(["4096"] * 7), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "swarmpaint gestures: error: a model of 3 network(s) of hidden layers "
        "4096,4096,4096,4096,4096,4096,4096 would unpack to 1223 MB, more than the 256 MB "
        "SwarmPaint reads: use smaller hidden layers or fewer networks"
    )
    assert not out.exists()


@pytest.mark.parametrize("name", ["new.csv", "model", "m.npz.tmp"])
def test_a_model_is_written_only_under_an_npz_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """A model saved as new.csv in the corpus folder broke the next training on it."""
    out = tmp_path / name
    argv = ["gestures", "train", "--synthetic", "10", "--epochs", "1", "--out", str(out)]
    assert main(argv) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith(f"gesture model {out} must be named .npz (it is a NumPy archive)")
    )
    assert not out.exists()


def test_a_stop_signal_while_the_model_is_written_waits_for_model_report_and_lines(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGTERM between the model and its report said only "interrupted", yet had replaced the
    model, and left a report folder mixing two runs."""
    import os
    import signal

    model, report = tmp_path / "m.npz", tmp_path / "report"
    report.mkdir()
    (report / "confusion.png").write_bytes(b"an older run's")
    real_write = training.write_report

    def signalled_write(*args: object, **kwargs: object) -> object:
        os.kill(os.getpid(), signal.SIGTERM)  # arrives as the report is written
        return real_write(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(training, "write_report", signalled_write)
    argv = ["gestures", "train", "--synthetic", "20", "--epochs", "1", "--members", "1"]
    assert main([*argv, "--test", "5", "--out", str(model), "--report", str(report)]) == 130
    out, err = capsys.readouterr()
    assert f"model written to {model}" in out
    assert err.strip().endswith("interrupted by SIGTERM")
    assert (report / "confusion.png").read_bytes().startswith(b"\x89PNG")
    assert json.loads((report / "report.json").read_text())["n"] == 9 * 5


def test_weights_that_do_not_fit_float16_are_refused_not_saved(tmp_path: Path) -> None:
    from swarmpaint.errors import ModelError
    from swarmpaint.gestures.classifier import GestureClassifier

    big = GestureClassifier.ensemble([load_default()])  # the shipped one stays as it is
    net = big.networks_[0]
    big.networks_ = [dataclasses.replace(net, coefs=[net.coefs[0] * 1e6, *net.coefs[1:]])]
    with pytest.raises(ModelError, match=r"do not fit float16 \(largest .*\): save it as float32"):
        big.save(tmp_path / "m.npz", weights_dtype="float16")
    assert not (tmp_path / "m.npz").exists()
    assert GestureClassifier.load(big.save(tmp_path / "m.npz")).networks_[0].coefs[0].max() > 1e3


def _small_bench(tmp_path: Path) -> list[str]:
    """`bench gestures` on a small corpus written to ``tmp_path``, with tiny folds."""
    corpus = _write_corpus(tmp_path / "real")
    argv = ["bench", "gestures", "--real", str(corpus), "--no-mediapipe", "--n", "10"]
    return [*argv, "--jobs", "1", "--epochs", "2", "--synthetic", "10", "--fixtures", str(tmp_path)]


def test_bench_gestures_validates_by_source(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A small corpus: one fold per source, each scored by a model that never saw it."""
    argv = _small_bench(tmp_path)
    assert main([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    loso = result["loso"]
    assert [r["source"] for r in loso["sources"]] == [
        "team0__hands",
        "team1__hands",
        "team2__hands",
    ]
    assert sum(r["n"] for r in loso["sources"]) == loso["pooled"]["n"] == 9 * 12 * 3 + 6
    assert 0.0 <= loso["worst_accuracy"] <= loso["mean_accuracy"] <= 1.0
    streams = result["streams"]
    assert streams["none_minutes"] >= 3 * 2.0 - 1e-9  # two minutes of none per source
    assert streams["held_streams"] == 3 * 8 * 5
    assert 0 <= streams["missed"] <= streams["held_streams"]
    assert sum(streams["false_by_source"].values()) == streams["false_commands"]
    assert set(streams["false_by_source"]) <= {r["source"] for r in loso["sources"]}
    # the sweep replays the very same streams: the default smoothing's row is the main figures
    sweep = {r["smoothing_s"]: r for r in streams["smoothing_sweep"]}
    assert set(sweep) == {0.15, 0.25, 0.35}
    default = sweep[Config().gestures.smoothing_s]
    assert {k: default[k] for k in ("false_commands", "missed", "switch_delay_s")} == {
        k: streams[k] for k in ("false_commands", "missed", "switch_delay_s")
    }
    assert sweep[0.35]["switch_delay_s"] > sweep[0.15]["switch_delay_s"] + 0.2
    assert result["real"]["available"] is False  # no fixtures in that folder
    assert loso["seed"] == training.Recipe().seed
    # 12 hands a gesture are too few to calibrate on a fifth of them: nothing is calibrated
    cal = loso["calibrated"]
    assert cal["accepted"] == 0
    assert [r["n"] for r in cal["sources"]] == [r["n"] for r in loso["sources"]]
    assert all(r["after"] == r["before"] for r in cal["sources"])


def test_bench_gestures_scores_the_suggested_threshold_too(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Any none acceptance allowed: 0.50 is suggested, and the same folds and streams are scored
    at it. A lower threshold accepts every hand the default accepts, and more."""
    argv = [*_small_bench(tmp_path), "--max-none-accepted", "1.0"]
    assert main([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    loso = result["loso"]
    at = loso["at_suggested"]
    assert loso["suggested_threshold"] == at["threshold"] == 0.5
    assert at["none_accepted_rate"] >= loso["pooled"]["none_accepted_rate"]
    # these small folds are unsure of many none hands: at 0.50 strictly more of them pass
    assert at["none_accepted_rate"] > loso["pooled"]["none_accepted_rate"]
    assert 0.0 <= at["worst_accuracy"] <= at["mean_accuracy"] <= 1.0
    assert 0 <= at["missed"] <= result["streams"]["held_streams"]
    assert 0.0 <= at["heldout_synthetic_accuracy"] <= 1.0
    # the synthetic figure at 0.50, scored independently; on these hands it is not the default one
    hands = training.synthetic_hands(10, training.TEST_SEED)
    p = load_default().probabilities(features(hands.landmarks))
    assert at["heldout_synthetic_accuracy"] == float(np.mean(predict(p, 0.5) == hands.labels))
    assert at["heldout_synthetic_accuracy"] != result["heldout_synthetic"]["accuracy"]
    text = format_text(result)
    assert "lowest threshold with real none accepted <= 100.0 %: 0.50; scored at it:" in text
    assert f"held-out synthetic people {100 * at['heldout_synthetic_accuracy']:.2f} %" in text
    # chosen without each source, the threshold is 0.50 too: the same hands are accepted
    left = loso["threshold_left_out"]
    assert left["thresholds"] == [0.5] * len(loso["sources"])
    assert left["none_accepted_rate"] == at["none_accepted_rate"]
    assert left["mean_accuracy"] == pytest.approx(at["mean_accuracy"])
    assert "that threshold chosen on the other sources alone (0.50-0.50)" in text


def test_bench_gestures_repeats_its_figures_for_a_seed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same --seed gives the same table to the digit; the seed is printed with it."""
    argv = _small_bench(tmp_path)
    runs = []
    for _ in range(2):
        assert main([*argv, "--seed", "7", "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0]["loso"]["seed"] == 7
    assert runs[0]["loso"] == runs[1]["loso"]
    assert runs[0]["streams"] == runs[1]["streams"]
    threshold = Config().gestures.min_confidence
    assert f"threshold {threshold:.2f}, seed 7):" in format_summary(runs[0]["loso"])
    assert runs[0]["loso"]["members"] == 1
    assert main([*argv, "--members", "2", "--json"]) == 0
    pair = json.loads(capsys.readouterr().out)["loso"]
    assert pair["members"] == 2
    assert "seed 1, 2 networks a fold):" in format_summary(pair)
