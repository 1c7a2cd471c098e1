"""The MediaPipe cost measurement on a short clip cut from the real video."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from swarmpaint.experiments.mediapipe_cost import format_mediapipe, measure_mediapipe
from swarmpaint.perception.sources import VideoSource

pytestmark = pytest.mark.fixtures

N_FRAMES = 8


@pytest.fixture(scope="module")
def clip(fixtures_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first frames of the real video as a nearly lossless MJPG clip, with golden landmarks."""
    folder = tmp_path_factory.mktemp("clip")
    path = folder / "clip.avi"
    writer = None
    with VideoSource(fixtures_dir / "video" / "asl_hand.25fps.mp4") as video:
        for i, (_, image) in enumerate(video):
            if i == N_FRAMES:
                break
            if writer is None:
                size = (image.shape[1], image.shape[0])
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, size)
                writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
            writer.write(image)
    assert writer is not None
    writer.release()
    golden = json.loads((fixtures_dir / "video" / "asl_hand.full.json").read_text())
    (folder / "clip.full.json").write_text(json.dumps(golden[:N_FRAMES]))
    return path


def test_measure_on_clip(clip: Path, hand_model_path: Path) -> None:
    result = measure_mediapipe(clip, hand_model_path, image_mode_frames=3)
    assert result["available"] is True
    assert result["frames"] == N_FRAMES
    assert result["image_size_px"] == [620, 1080]
    assert result["hand_found_fraction"] == 1.0
    video = result["video_ms_per_frame"]
    assert 0 < video["median"] <= video["p95"]
    assert result["video_fps"] == pytest.approx(1000.0 / video["mean"])
    assert result["golden"]["frames"] == N_FRAMES
    assert result["golden"]["fraction_within_tolerance"] == 1.0
    assert result["golden"]["mean_error_px"] < 5.0
    text = format_mediapipe(result)
    assert "clip.avi (8 frames, 620x1080 px)" in text
    assert "100.0 % of frames within 10 px" in text


def test_missing_video_is_reported_not_raised(tmp_path: Path) -> None:
    result = measure_mediapipe(tmp_path / "none.mp4")
    assert result["available"] is False
    assert "none.mp4" in result["reason"]
    assert "not measured" in format_mediapipe(result)
