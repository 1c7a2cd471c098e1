"""Per-frame errors in the run loop: a frame with bad hand data is dropped and counted (warned
about, rate-limited), and the session goes on; the report and the snapshot show the count."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pytest

from swarmpaint.app.operator_runs import demo_report, make_fleet
from swarmpaint.app.runtime import FrameDrops, Runtime, ScheduledFrames
from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.session import Mode
from swarmpaint.vehicles.clock import SimClock

FPS = 30.0


def _hand(landmarks: np.ndarray, t_s: float) -> HandObservation:
    return HandObservation(landmarks, Handedness.RIGHT, 640, 480, t_s)


def _gesture_frames(gesture: Gesture, t0_s: float, t1_s: float) -> list[Frame]:
    lm = pose_landmarks(gesture, (320.0, 240.0), 100.0, seed=3)
    return [Frame(float(t), (_hand(lm, float(t)),)) for t in np.arange(t0_s, t1_s, 1 / FPS)]


DEGENERATE = {
    "all landmarks equal": np.full((21, 3), 0.5),
    "all landmarks 1e300": np.full((21, 3), 1e300),
    "landmarks of 1e300 and -1e300": np.where(np.arange(63).reshape(21, 3) % 2, 1e300, -1e300),
    "a NaN landmark": np.where(np.arange(63).reshape(21, 3) == 7, np.nan, 0.5),
}


class Screen:
    def __init__(self) -> None:
        self.snapshots: list[dict[str, Any]] = []

    def publish(self, snapshot: dict[str, Any]) -> None:
        self.snapshots.append(snapshot)

    def actions(self) -> list[dict[str, Any]]:
        return []


@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_a_degenerate_hand_frame_is_dropped_and_the_session_goes_on(
    name: str, caplog: pytest.LogCaptureFixture
) -> None:
    bad_t_s = 0.5
    frames = [
        *_gesture_frames(Gesture.THUMBS_UP, 0.0, bad_t_s),
        Frame(bad_t_s, (_hand(DEGENERATE[name], bad_t_s),)),
        *_gesture_frames(Gesture.THUMBS_UP, bad_t_s + 1 / FPS, 2.0),
        Frame(2.0, ()),
    ]
    cfg = Config()
    screen = Screen()
    with make_fleet(cfg) as fleet, caplog.at_level(logging.WARNING):
        rt = Runtime(cfg, fleet, ScheduledFrames(frames), SimClock(), publisher=screen)
        result = rt.run(max_duration_s=8.0)
    assert result.dropped_frames == 1
    assert result.frames == len(frames)
    assert [c.name for c in result.commands] == ["take_off"]
    assert rt.session is not None
    assert rt.session.mode == Mode.HOVER
    assert screen.snapshots[-1]["status"]["dropped_frames"] == 1
    dropped = [r for r in caplog.records if "dropped 1 frame(s)" in r.getMessage()]
    assert len(dropped) == 1
    report = demo_report(result, cfg, {})
    assert report["dropped_frames"] == 1
    assert report["stopped_by"] is None


def test_a_stream_of_bad_frames_is_logged_once_per_interval_and_every_one_counted(
    caplog: pytest.LogCaptureFixture,
) -> None:
    # 10 s of garbage at 30 frames/s: 300 frames dropped, two log lines (t = 0 s and t = 5 s)
    bad = [Frame(float(t), (_hand(DEGENERATE["all landmarks equal"], float(t)),))
           for t in np.arange(0.0, 10.0, 1 / FPS)]  # fmt: skip
    cfg = Config()
    with make_fleet(cfg) as fleet, caplog.at_level(logging.WARNING):
        rt = Runtime(cfg, fleet, ScheduledFrames(bad), SimClock())
        result = rt.run(max_duration_s=10.5)
    assert result.dropped_frames == len(bad) == 300
    lines = [r.getMessage() for r in caplog.records if "bad hand data" in r.getMessage()]
    assert len(lines) == 2
    assert lines[0].startswith("dropped 1 frame(s)")
    assert lines[1].startswith("dropped 150 frame(s)")  # the ones after the first line, to 5 s


def test_frame_drops_rate_limit_by_the_callers_clock(caplog: pytest.LogCaptureFixture) -> None:
    drops = FrameDrops(every_s=1.0)
    with caplog.at_level(logging.WARNING):
        for k in range(100):  # one drop every 0.05 s for 5 s
            drops.drop(0.05 * k, InputDataError(f"bad {k}"))
    assert drops.count == 100
    lines = [r.getMessage() for r in caplog.records]
    assert [line.split(" frame")[0] for line in lines] == ["dropped 1"] + ["dropped 20"] * 4
    assert "latest: bad 80" in lines[-1]
