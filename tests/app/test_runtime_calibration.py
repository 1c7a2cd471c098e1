"""The Calibrate button in the run loop: real hands stand in for the camera, on a simulated clock.

A real person's landmark rows (the real-hands corpus, source BubuPenguin) follow the calibration's
prompts at 30 fps as camera frames; the calibration is started by the same action the operator
screen sends. While it records, the person's gestures command nothing; an accepted model is
swapped in and written, a refused or cancelled one changes nothing.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_runtime_loop import FakeScreen

from swarmpaint.app.live_calibration import MAX_RATE_HZ, LiveCalibration, Stage
from swarmpaint.app.operator_runs import make_fleet
from swarmpaint.app.runtime import Runtime, ScheduledFrames
from swarmpaint.config import Config
from swarmpaint.gestures import calibration
from swarmpaint.gestures.classifier import GestureClassifier, load_default
from swarmpaint.gestures.realdata import load_real_hands
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.session import Mode
from swarmpaint.ui.protocol import parse_action
from swarmpaint.vehicles.clock import SimClock

RATE_HZ = 30.0
SIZE_PX = 480
BUBU = tuple(g for g in calibration.CALIBRATION_ORDER[:-1] if g is not Gesture.ROCK)
"""The command gestures BubuPenguin's source shows (all but rock)."""
BUBU_ACTION = parse_action(json.dumps({"type": "calibrate", "gestures": [g.value for g in BUBU]}))
"""The page's action, decoded and validated as the operator server does."""
HELD_ROWS = 20
"""Consecutive corpus rows a simulated person cycles through while holding one gesture."""
LIMIT_S = 3600.0
"""Simulated time after which a run that never finishes its calibration fails [s]."""


def _person(real_hands_dir: Path) -> dict[str, np.ndarray]:
    """One real person's hands of every class they show, in recording order."""
    real = load_real_hands(real_hands_dir)
    bubu = real.source(real.sources.index("BubuPenguin__OpenCV-Workshop"))
    return {name: bubu.landmarks[bubu.labels == name] for name in set(bubu.labels.tolist())}


def _frame(t_s: float, hand: np.ndarray | None) -> Frame:
    if hand is None:
        return Frame(t_s)
    norm = np.c_[0.5 + 0.35 * np.asarray(hand)[:, :2], np.zeros(21)]
    return Frame(t_s, (HandObservation(norm, Handedness.RIGHT, SIZE_PX, SIZE_PX, t_s),))


def _following(
    steps: Sequence[calibration.Step], rows: dict[str, np.ndarray], held: int = HELD_ROWS
) -> list[Frame]:
    """Camera frames of a person showing each prompted gesture: ``held`` consecutive rows of
    it over and over (a gesture held still varies little), each gesture from its own start."""
    frames = []
    for j, step in enumerate(steps):
        hands = rows[step.gesture.value]
        n = round((step.end_s - step.start_s) * RATE_HZ)
        shown = [hands[(37 * j + i % held) % len(hands)] for i in range(n)]
        frames += [_frame(step.start_s + i / RATE_HZ, h) for i, h in enumerate(shown)]
    return frames


def _run(
    cfg: Config, frames: list[Frame], actions: list[dict[str, Any]], max_s: float = LIMIT_S
) -> tuple[Runtime, list[dict[str, Any]], GestureClassifier]:
    """The loop on ``frames`` with ``actions`` sent at its start, until the calibration ends;
    its published snapshots and a last one."""
    screen = FakeScreen(actions)
    model = load_default()
    with make_fleet(cfg) as fleet:
        rt = Runtime(cfg, fleet, ScheduledFrames(frames), SimClock(), model, publisher=screen)
        rt.run(until=_settled, max_duration_s=max_s)
        return rt, [*screen.snapshots, rt.snapshot()], model


def _settled(rt: Runtime) -> bool:
    """The calibration has finished. While its fit runs in the worker thread the simulated loop
    waits for it, so the next tick picks the outcome up however slow the machine is."""
    if rt.calibration is None:
        return False
    rt.calibration.join()
    return rt.calibration.finished


def _cfg(tmp_path: Path) -> Config:
    return Config().replace("gestures", calibration_out=str(tmp_path / "me.npz"))


@pytest.mark.fixtures
def test_calibration_from_the_screen_swaps_the_model_and_saves_it(
    real_hands_dir: Path, tmp_path: Path
) -> None:
    steps = calibration.schedule(gestures=BUBU)
    rt, snaps, shipped = _run(
        _cfg(tmp_path), _following(steps, _person(real_hands_dir)), [BUBU_ACTION]
    )
    assert rt.calibration is not None
    assert rt.calibration.stage == Stage.ACCEPTED, rt.calibration.snapshot(rt.t_s)
    # a thumbs up held 3 s (take off) and every other gesture were shown: none commanded
    assert rt.session is not None
    assert list(rt.session.commands) == []
    assert rt.session.mode == Mode.LANDED
    # the model flown now is the adapted one, and it is the one written
    assert rt.model is not shipped
    written = GestureClassifier.load(tmp_path / "me.npz")
    assert set(written.metadata_["calibrated"]["after"]) == {g.value for g in (*BUBU, Gesture.NONE)}
    nets = zip(rt.model.networks_, written.networks_, shipped.networks_, strict=True)
    for mine, saved, before in nets:
        np.testing.assert_allclose(mine.coefs[-1], saved.coefs[-1], atol=1e-3)  # float32 file
        np.testing.assert_array_equal(mine.coefs[0], before.coefs[0])
        assert not np.allclose(mine.coefs[-1], before.coefs[-1])
    # the screen showed every prompt in the schedule's order, then adapting, then the table
    shown = [s["calibration"] for s in snaps if s.get("calibration")]
    prompts = [(c["gesture"], c["way"]) for c in shown if c["stage"] == "recording"]
    assert list(dict.fromkeys(prompts)) == [(s.gesture.value, s.way) for s in steps]
    assert ("three", "thumb + index + middle") in prompts  # three is asked for both ways
    assert any(c["stage"] == "adapting" for c in shown)
    final = snaps[-1]["calibration"]
    assert final["stage"] == "accepted"
    assert final["saved_to"] == str(tmp_path / "me.npz")
    assert {row["gesture"] for row in final["table"]} == {g.value for g in (*BUBU, Gesture.NONE)}
    assert all(row["after"] >= row["before"] for row in final["table"])
    assert "accepted" in snaps[-1]["notice"]["text"]


def _swapped(rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A person who shows four when asked for two (and two for four) except at the end of each
    recording: the fit learns the swap and the held-back hands get worse."""
    out = {name: r[:HELD_ROWS] for name, r in rows.items()}
    lead_n, rec_n = round(1.5 * RATE_HZ), round(3.0 * RATE_HZ)
    for name, other in (("two", "four"), ("four", "two")):
        fake = np.repeat(rows[other][:HELD_ROWS], 3, axis=0)[: lead_n + 2 * rec_n // 3]
        out[name] = np.concatenate([fake, rows[name][: rec_n - 2 * rec_n // 3]])
    return out


@pytest.mark.fixtures
def test_a_refused_calibration_keeps_the_model_and_writes_nothing(
    real_hands_dir: Path, tmp_path: Path
) -> None:
    steps = calibration.schedule(gestures=BUBU)
    frames = _following(steps, _swapped(_person(real_hands_dir)), held=10_000)
    rt, snaps, shipped = _run(_cfg(tmp_path), frames, [BUBU_ACTION])
    final = snaps[-1]["calibration"]
    assert final["stage"] == "refused"
    assert rt.model is shipped
    assert not (tmp_path / "me.npz").exists()
    rows = {row["gesture"]: row for row in final["table"]}
    assert any(rows[g]["after"] < rows[g]["before"] for g in ("two", "four"))
    assert final["reason"].startswith("worse on")
    assert final["saved_to"] is None


def test_too_few_hands_names_the_gestures_and_changes_nothing(tmp_path: Path) -> None:
    steps = calibration.schedule(gestures=(Gesture.ONE, Gesture.FIVE))
    frames = [_frame(k / RATE_HZ, None) for k in range(round(steps[-1].end_s * RATE_HZ))]
    action = {"type": "calibrate", "gestures": ["one", "five"]}
    rt, snaps, shipped = _run(_cfg(tmp_path), frames, [action])
    final = snaps[-1]["calibration"]
    assert final["stage"] == "failed"
    assert final["missing"] == ["one", "five", "none"]
    assert "too few hands of one, five, none" in final["message"]
    assert "keep the hand in view" in final["message"]
    assert rt.model is shipped
    assert not (tmp_path / "me.npz").exists()
    recording = [s["calibration"] for s in snaps if s["calibration"]["stage"] == "recording"]
    assert recording
    assert not any(c["hand_seen"] for c in recording)


def _loop(cfg: Config, frames: list[Frame], screen: FakeScreen) -> Runtime:
    fleet = make_fleet(cfg).__enter__()
    rt = Runtime(cfg, fleet, ScheduledFrames(frames), SimClock(), load_default(), publisher=screen)
    rt._start()
    return rt


def _ticks(rt: Runtime, seconds_s: float) -> list[str]:
    """Tick the loop for ``seconds_s``; the names of the commands fired."""
    dt_s = 1.0 / rt.cfg.swarm.control_rate_hz
    names: list[str] = []
    for _ in range(round(seconds_s / dt_s)):
        names += [c.name for c in rt.tick(rt.t_s + dt_s)]
    return names


def test_cancel_ends_it_with_nothing_changed_and_gestures_count_again(tmp_path: Path) -> None:
    from test_runtime_loop import _frames

    cfg = _cfg(tmp_path)
    frames = _frames(Gesture.THUMBS_UP, 0.0, 20.0)
    screen = FakeScreen([parse_action('{"type": "calibrate"}')])
    rt = _loop(cfg, frames, screen)
    shipped = rt.model
    try:
        assert _ticks(rt, 4.0) == []  # thumbs up held 4 s: no take-off while calibrating
        snap = rt.snapshot()["calibration"]
        assert snap["stage"] == "recording"
        assert snap["gesture"] == "one"
        assert snap["steps"] == 10  # eight gestures, three twice (both ways), none
        assert snap["hand_seen"] is True
        # 4 s in: step one (1.5 s lead-in, 3 s recording) is recording, 2.5 s of 3 s done
        assert snap["phase"] == "hold"
        assert snap["left_s"] == pytest.approx(0.5, abs=0.03)
        assert snap["step_progress"] == pytest.approx(2.5 / 3.0, abs=0.01)
        assert snap["progress"] == pytest.approx(4.0 / (8 * 4.5 + 6.5), abs=0.01)
        assert snap["hands"]["one"] == pytest.approx(2.5 * 30, abs=2)
        screen.pending.append({"type": "take_off"})  # the button is refused too
        assert _ticks(rt, 0.1) == []
        assert "calibrating" in rt.snapshot()["notice"]["text"]
        screen.pending.append({"type": "cancel_calibration"})
        _ticks(rt, 0.1)
        assert rt.calibration is None
        assert rt.snapshot()["calibration"] is None
        assert rt.snapshot()["notice"]["text"] == "calibration cancelled: the model is unchanged"
        assert rt.model is shipped
        assert "take_off" in _ticks(rt, 3.0)  # the same thumbs up now takes off
    finally:
        rt.fleet.close()
    assert not (tmp_path / "me.npz").exists()


def test_calibrate_without_a_camera_is_refused_at_once(tmp_path: Path) -> None:
    """It started, counted down and only then found too few hands."""
    cfg = _cfg(tmp_path)
    screen = FakeScreen([{"type": "calibrate"}])
    fleet = make_fleet(cfg).__enter__()
    rt = Runtime(cfg, fleet, ScheduledFrames([]), SimClock(), load_default(), publisher=screen,
                 camera_warning=lambda: "no camera: none at index 0")  # fmt: skip
    rt._start()
    try:
        _ticks(rt, 0.1)
        assert rt.calibration is None
        notice = rt.snapshot()["notice"]
        assert notice["kind"] == "ignored"
        assert notice["text"] == "calibrate not possible: no camera: none at index 0"
    finally:
        rt.fleet.close()


def test_calibrate_is_refused_unless_landed_and_emergency_land_still_works(
    tmp_path: Path,
) -> None:
    screen = FakeScreen([{"type": "take_off"}])
    rt = _loop(_cfg(tmp_path), [], screen)
    try:
        assert _ticks(rt, 0.1) == ["take_off"]
        screen.pending.append({"type": "calibrate"})
        _ticks(rt, 0.1)
        assert rt.calibration is None
        notice = rt.snapshot()["notice"]
        assert notice["kind"] == "ignored"
        assert "land the swarm first" in notice["text"]
        screen.pending.append({"type": "emergency_land"})
        assert _ticks(rt, 0.1) == ["emergency_land"]
    finally:
        rt.fleet.close()


@pytest.mark.parametrize(
    ("gestures", "reason"),
    [("one", "give 1 to 8"), (["none"], "not a command gesture"), (["two", "two"], "twice")],
)
def test_a_bad_gesture_list_reaching_the_loop_is_refused(
    tmp_path: Path, gestures: Any, reason: str
) -> None:
    screen = FakeScreen([{"type": "calibrate", "gestures": gestures}])
    rt = _loop(_cfg(tmp_path), [], screen)
    try:
        _ticks(rt, 0.1)
        assert rt.calibration is None
        assert reason in rt.snapshot()["notice"]["text"]
    finally:
        rt.fleet.close()


def test_recorded_hands_are_bounded_whatever_the_frame_rate(tmp_path: Path) -> None:
    cal = LiveCalibration(load_default(), 10.0, tmp_path / "x.npz", 0.7, (Gesture.ONE,))
    hand = np.ones((21, 3))
    for k in range(int(cal.duration_s * 1000)):  # a 1 kHz camera
        cal.feed(10.0 + k / 1000, hand)
    recorded_s = sum(s.end_s - s.record_s for s in cal.steps)
    assert sum(cal.snapshot(10.0)["hands"].values()) <= MAX_RATE_HZ * recorded_s + len(cal.steps)
    assert cal.snapshot(10.0)["hands"]["one"] >= 0.9 * MAX_RATE_HZ * 3.0


def test_run_checks_the_calibration_output_path_before_it_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from swarmpaint.app.cli import main

    config = tmp_path / "c.toml"
    config.write_text(f'[gestures]\ncalibration_out = "{tmp_path}"\n')
    assert main(["run", "--config", str(config), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert "gestures.calibration_out" in err
    assert "is a directory" in err
