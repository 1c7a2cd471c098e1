"""The live pipeline on real hands: real photos through MediaPipe, the shipped model and the session.

Each photo is shown to the hand tracker as a steady 15 fps camera stream (VIDEO mode, so MediaPipe
tracks it from frame to frame as it does a webcam's), then the hand leaves the view. A real thumbs
up held for 2 s takes the swarm off; real open hands do nothing while landed.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from swarmpaint.app.operator_runs import make_fleet
from swarmpaint.app.runtime import Runtime, ScheduledFrames
from swarmpaint.config import Config
from swarmpaint.perception.landmarker import HandTracker
from swarmpaint.perception.types import Frame
from swarmpaint.session import Mode
from swarmpaint.vehicles.clock import SimClock

FPS_HZ = 15.0
HOLD_S = 2.0


def _camera_stream(photo: Path, model: Path) -> list[Frame]:
    image = cv2.imread(str(photo))
    assert image is not None, f"cannot read {photo}"
    times = np.arange(0.0, HOLD_S, 1.0 / FPS_HZ)
    with HandTracker(model, running_mode="video") as tracker:
        frames = [tracker.detect(image, float(t)) for t in times]
    return [*frames, *(Frame(HOLD_S + k / FPS_HZ) for k in range(int(2 * FPS_HZ)))]


def _fly(frames: list[Frame]) -> tuple[list[str], Mode]:
    cfg = Config()
    with make_fleet(cfg) as fleet:
        runtime = Runtime(cfg, fleet, ScheduledFrames(frames), SimClock())
        result = runtime.run(max_duration_s=HOLD_S + 3.0)
        return [c.name for c in result.commands], runtime.session.mode


@pytest.mark.parametrize(
    "photo", ["hand_thumb_up.jpg", "thumbs-up_960px.jpg", "hand_landmarker_test_image.jpg"]
)
def test_a_real_thumbs_up_held_takes_off(
    fixtures_dir: Path, hand_model_path: Path, photo: str
) -> None:
    frames = _camera_stream(fixtures_dir / "photos" / photo, hand_model_path)
    assert sum(1 for f in frames if f.hands) >= 0.9 * HOLD_S * FPS_HZ
    names, mode = _fly(frames)
    assert names == ["take_off"]
    assert mode == Mode.HOVER


def test_real_open_hands_do_nothing_while_landed(fixtures_dir: Path, hand_model_path: Path) -> None:
    frames = _camera_stream(fixtures_dir / "photos" / "hands.jpg", hand_model_path)
    assert all(len(f.hands) == 2 for f in frames if f.timestamp_s < HOLD_S)
    names, mode = _fly(frames)
    assert names == []
    assert mode == Mode.LANDED
