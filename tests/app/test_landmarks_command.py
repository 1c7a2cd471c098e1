"""``swarmpaint landmarks``: the real ASL video through MediaPipe into a recording, then replayed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from swarmpaint.app.cli import main
from swarmpaint.perception.recording import read_recording

N_FRAMES = 100
FPS_HZ = 25.0


def _video(fixtures_dir: Path) -> Path:
    return fixtures_dir / "video" / "asl_hand.25fps.mp4"


def _convert(fixtures_dir: Path, model: Path, out: Path, *extra: str) -> int:
    argv = ["landmarks", "--video", str(_video(fixtures_dir)), "--out", str(out)]
    return main([*argv, "--hand-model", str(model), *extra])


@pytest.fixture(scope="module")
def recording(
    fixtures_dir: Path, hand_model_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    out = tmp_path_factory.mktemp("landmarks") / "asl.jsonl.gz"
    status = _convert(fixtures_dir, hand_model_path, out, "--no-mirror", "--max-frames", "100")
    assert status == 0
    return out


def test_recording_has_the_videos_frames_timing_and_meta(recording: Path) -> None:
    meta, frames = read_recording(recording)
    assert meta == {
        "source": "video",
        "description": "hand landmarks of the video asl_hand.25fps.mp4",
        "video": "asl_hand.25fps.mp4",
        "frames": N_FRAMES,
        "fps_hz": FPS_HZ,
        "mirror": False,
    }
    assert len(frames) == N_FRAMES
    np.testing.assert_allclose(
        [f.timestamp_s for f in frames], np.arange(N_FRAMES) / FPS_HZ, atol=1e-12
    )
    assert all(f.image_bgr is None for f in frames)


def test_recorded_landmarks_match_the_golden_file(fixtures_dir: Path, recording: Path) -> None:
    golden = json.loads((fixtures_dir / "video" / "asl_hand.full.json").read_text())
    _, frames = read_recording(recording)
    errors_px = []
    for frame, expected in zip(frames, golden[:N_FRAMES], strict=True):
        if not frame.hands:
            errors_px.append(np.inf)
            continue
        expected_px = np.asarray(expected)[:, :2]
        errors_px.append(
            min(
                float(np.linalg.norm(h.landmarks_px[:, :2] - expected_px, axis=1).mean())
                for h in frame.hands
            )
        )
    # Same tolerance as tests/perception: mean landmark error below 10 px (620 x 1080 px frames).
    assert np.mean(np.asarray(errors_px) < 10.0) >= 0.95


def test_demo_replays_the_recording_without_commands(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "demo"
    status = main(["demo", "--recording", str(recording), "--headless", "--out", str(out)])
    report = json.loads((out / "report.json").read_text())
    # Sign-language hand shapes held for 4 s give the (landed) session no command, so no mission
    # phase is completed; a user's recording is judged on safety alone: exit status 0.
    assert report["frames"] == N_FRAMES
    assert report["recording"]["source"] == "video"
    assert report["command_names"] == []
    assert report["phases_completed"] == []
    assert status == 0


def test_mirror_flag_and_config_default(
    fixtures_dir: Path, hand_model_path: Path, recording: Path, tmp_path: Path
) -> None:
    mirrored = tmp_path / "mirrored.jsonl"
    assert _convert(fixtures_dir, hand_model_path, mirrored, "--max-frames", "10") == 0
    meta_m, frames_m = read_recording(mirrored)
    assert meta_m["mirror"] is True  # gestures.mirror of the default configuration
    _, frames = read_recording(recording)
    for plain, flipped in zip(frames[:10], frames_m, strict=True):
        assert [h.handedness for h in flipped.hands] == [h.handedness for h in plain.hands]
        a, b = plain.hands[0].landmarks_norm, flipped.hands[0].landmarks_norm
        width_px = plain.hands[0].image_width_px
        assert np.abs((1.0 - b[:, 0]) - a[:, 0]).mean() * width_px < 10.0
        assert np.abs(b[:, 1] - a[:, 1]).mean() * plain.hands[0].image_height_px < 10.0

    cfg_file = tmp_path / "cfg.toml"
    cfg_file.write_text("[gestures]\nmirror = false\n", encoding="utf-8")
    plain_out = tmp_path / "plain.jsonl"
    extra = ("--max-frames", "1", "--config", str(cfg_file))
    assert _convert(fixtures_dir, hand_model_path, plain_out, *extra) == 0
    assert read_recording(plain_out)[0]["mirror"] is False


def test_bad_video_and_output_are_clear_errors(
    fixtures_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.jsonl.gz"
    assert main(["landmarks", "--video", str(tmp_path / "none.mp4"), "--out", str(out)]) == 2
    assert "none.mp4 does not exist" in capsys.readouterr().err
    not_video = fixtures_dir / "video" / "asl_hand.full.json"
    assert main(["landmarks", "--video", str(not_video), "--out", str(out)]) == 2
    assert "is not a video OpenCV can read" in capsys.readouterr().err
    assert not out.exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    bad_out = blocker / "r.jsonl.gz"
    assert main(["landmarks", "--video", str(_video(fixtures_dir)), "--out", str(bad_out)]) == 2
    assert "cannot write recording" in capsys.readouterr().err
    video = str(_video(fixtures_dir))
    with pytest.raises(SystemExit, match="2"):
        main(["landmarks", "--video", video, "--out", str(out), "--max-frames", "0"])
    assert "argument --max-frames: value = 0: must be at least 1" in capsys.readouterr().err


def test_a_video_without_a_hand_writes_nothing_and_says_so(
    hand_model_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    video = tmp_path / "wall.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), FPS_HZ, (160, 120))
    for shade in range(8):
        writer.write(np.full((120, 160, 3), 30 * shade, np.uint8))
    writer.release()
    out = tmp_path / "wall.jsonl.gz"
    argv = ["landmarks", "--video", str(video), "--out", str(out)]
    status = main([*argv, "--hand-model", str(hand_model_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1, err
    assert "no hand found in any of the 8 frames" in err[0]
    assert not out.exists()
