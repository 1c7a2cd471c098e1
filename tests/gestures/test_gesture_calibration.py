"""Calibration to one operator: real rows stand in for the camera; worse calibrations refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmpaint.app.cli import main
from swarmpaint.errors import InputDataError
from swarmpaint.gestures import calibration
from swarmpaint.gestures.classifier import GestureClassifier, load_default
from swarmpaint.gestures.realdata import load_real_hands
from swarmpaint.gestures.training import LabelledHands
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.recording import write_recording
from swarmpaint.perception.types import Frame, Handedness, HandObservation

RATE_HZ = 30.0
SIZE_PX = 480


BUBU = (*(g for g in calibration.CALIBRATION_ORDER[:-1] if g is not Gesture.ROCK),)
"""The command gestures BubuPenguin's source shows (all but rock)."""


def _person(real_hands_dir: Path) -> dict[str, np.ndarray]:
    """One real person's hands of every class they show, in recording order."""
    real = load_real_hands(real_hands_dir)
    bubu = real.source(real.sources.index("BubuPenguin__OpenCV-Workshop"))
    return {name: bubu.landmarks[bubu.labels == name] for name in set(bubu.labels.tolist())}


def _recording(
    path: Path, rows: dict[str, np.ndarray], steps: tuple[calibration.Step, ...]
) -> Path:
    """A landmark recording of the person following the calibration's prompts at 30 fps."""
    frames, k = [], 0
    for step in steps:
        hands = rows[step.gesture.value]
        for i in range(round((step.end_s - step.start_s) * RATE_HZ)):
            t_s = step.start_s + i / RATE_HZ
            xy = 0.5 + 0.35 * hands[(k + i) % len(hands)]
            norm = np.c_[xy, np.zeros(21)]
            obs = HandObservation(norm, Handedness.RIGHT, SIZE_PX, SIZE_PX, t_s)
            frames.append(Frame(t_s, (obs,)))
        k += 37
    write_recording(path, frames, {"source": "test", "description": "calibration rows"})
    return path


@pytest.mark.fixtures
def test_calibrate_from_a_recording_of_real_rows(real_hands_dir: Path, tmp_path: Path) -> None:
    steps = calibration.schedule(lead_in_s=1.0, seconds_s=3.0, none_s=5.0, gestures=BUBU)
    rec = _recording(tmp_path / "me.jsonl.gz", _person(real_hands_dir), steps)
    out = tmp_path / "me.npz"
    argv = ["calibrate", "--recording", str(rec), "--lead-in", "1", "--out", str(out)]
    assert main([*argv, "--gestures", ",".join(g.value for g in BUBU)]) == 0
    personal = GestureClassifier.load(out)
    info = personal.metadata_["calibrated"]
    assert set(info["before"]) == {g.value for g in (*BUBU, Gesture.NONE)}
    assert all(info["after"][g] >= info["before"][g] for g in info["before"])
    assert len(personal.networks_) == len(load_default().networks_)
    # only the output layers change
    for mine, shipped in zip(personal.networks_, load_default().networks_, strict=True):
        np.testing.assert_array_equal(mine.coefs[0], shipped.coefs[0])
        assert not np.allclose(mine.coefs[-1], shipped.coefs[-1])


def _swapped(rows: dict[str, np.ndarray], n: int = 30) -> LabelledHands:
    """A person who showed four while asked for two and two while asked for four, except at
    the end of each: the calibration learns the swap and the held-back hands suffer."""
    parts, labels = [], []
    for g in (*BUBU, Gesture.NONE):
        name = g.value
        if name in ("two", "four"):
            other = "four" if name == "two" else "two"
            hands = np.concatenate([rows[other][: 2 * n], rows[name][:n]])
        else:
            hands = rows[name][: 3 * n]
        parts.append(hands)
        labels += [name] * len(hands)
    return LabelledHands(np.concatenate(parts), np.array(labels), np.zeros(len(labels), int))


@pytest.mark.fixtures
def test_a_calibration_that_makes_a_gesture_worse_is_refused(real_hands_dir: Path) -> None:
    model = load_default()
    result = calibration.calibrate(model, _swapped(_person(real_hands_dir)))
    assert not result.accepted
    assert result.model is model
    assert (
        result.after["two"] < result.before["two"] or result.after["four"] < result.before["four"]
    )
    assert "refused" in result.table()


@pytest.mark.fixtures
@pytest.mark.parametrize("shown", ["five", "four"])
def test_a_gesture_shown_in_another_ones_step_is_refused_for_what_it_costs_others(
    real_hands_dir: Path, tmp_path: Path, shown: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """An open palm (or a four, square in formation mode) shown while thumbs-up was asked for
    was accepted as "+43 points": the personal model then read most real open palms of every
    person as thumbs-up, which takes off and lands."""
    rows = _person(real_hands_dir)
    steps = calibration.schedule(lead_in_s=1.0, seconds_s=3.0, none_s=5.0,
                                 gestures=(Gesture.THUMBS_UP,))  # fmt: skip
    rec = _recording(tmp_path / "me.jsonl.gz", {**rows, "thumbs_up": rows[shown]}, steps)
    out = tmp_path / "me.npz"
    argv = ["calibrate", "--recording", str(rec), "--lead-in", "1", "--out", str(out)]
    assert main([*argv, "--gestures", "thumbs_up"]) == 1
    said = capsys.readouterr().out.splitlines()
    assert said[-1].startswith(f"calibration refused: it would cost other people {shown} (")
    assert said[-1].endswith(
        f"; the hands recorded for thumbs_up look like {shown}: show each gesture as asked and "
        "calibrate again; model unchanged"
    )
    assert not out.exists()


@pytest.mark.fixtures
def test_a_recording_shorter_than_the_schedule_says_so(
    real_hands_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """It was told to "keep the hand in view of the camera"."""
    steps = calibration.schedule(lead_in_s=1.0, gestures=(Gesture.ONE,))
    rec = _recording(tmp_path / "me.jsonl.gz", _person(real_hands_dir), steps)
    argv = ["calibrate", "--recording", str(rec), "--lead-in", "1", "--gestures", "one,five"]
    assert main([*argv, "--out", str(tmp_path / "me.npz")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"swarmpaint calibrate: error: recording {rec} lasts 10.0 s, the calibration's schedule "
        "14.0 s: record the whole schedule, or shorten it (--gestures, --seconds, "
        "--none-seconds, --lead-in)"
    )


def test_the_schedule_and_collection_follow_the_clock() -> None:
    steps = calibration.schedule(lead_in_s=1.0, seconds_s=2.0, none_s=3.0)
    assert list(dict.fromkeys(s.gesture for s in steps)) == list(calibration.CALIBRATION_ORDER)
    # three is asked for once each way, one after the other
    assert [s.name for s in steps if s.gesture is Gesture.THREE] == [
        "three (index + middle + ring)",
        "three (thumb + index + middle)",
    ]
    assert steps[0] == calibration.Step(Gesture.ONE, 0.0, 1.0, 3.0)
    assert steps[-1].end_s == pytest.approx(9 * 3.0 + 4.0)
    hand = np.ones((21, 3))
    hand[:, 0] = np.arange(21)  # a palm to take features in
    stream = [(k / 10, hand) for k in range(310)]
    data = calibration.collect(steps, stream)
    assert np.sum(data.labels == "one") == 20  # 1.0 .. 3.0 s at 10 Hz, lead-in dropped
    # a degenerate hand (every landmark in one place) counts as no hand, as in a live run
    flat = [(t_s, np.ones((21, 3)) if t_s < 2.0 else h) for t_s, h in stream]
    assert np.sum(calibration.collect(steps, flat).labels == "one") == 10
    assert np.sum(data.labels == "three") == 40
    assert data.conventions is not None
    assert np.sum(data.conventions == "thumb + index + middle") == 20
    assert np.sum(data.labels == "none") == 30
    with pytest.raises(InputDataError, match="too few hands of none"):
        calibration.collect(steps, stream[:280])
    # a way of three not shown is named
    gap = [(t_s, h) for t_s, h in stream if not 10.0 <= t_s < 12.0]
    with pytest.raises(
        InputDataError, match=r"too few hands of three \(thumb \+ index \+ middle\)"
    ):
        calibration.collect(steps, gap)
