"""Per-frame cost of MediaPipe hand tracking on a real video (paper III.B, issue "Benchmarks").

:func:`measure_mediapipe` reads a video frame by frame (decoding is timed apart) and times
:meth:`HandTracker.detect` per frame in VIDEO mode (tracking between frames) and, on the first
frames, in IMAGE mode (palm detection on every frame). When the video has MediaPipe's golden
per-frame landmarks beside it (``<name>.full.json`` as in the tfjs-models test data), it also
reports how far our landmarks are from them. ``swarmpaint bench gestures`` quotes these figures.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.experiments.fixtures import default_fixtures_dir
from swarmpaint.perception.landmarker import HandTracker, RunningMode
from swarmpaint.perception.sources import VideoSource

log = logging.getLogger(__name__)

FIXTURE_VIDEO = Path("video") / "asl_hand.25fps.mp4"
GOLDEN_SUFFIX = ".full.json"
GOLDEN_TOLERANCE_PX = 10.0
"""A frame is 'close to golden' when its mean landmark error is below this many pixels."""


def default_video_path() -> Path | None:
    """The real hand video of the test fixtures (``SWARMPAINT_FIXTURES`` or ``../shared/fixtures``)."""
    path = default_fixtures_dir() / FIXTURE_VIDEO
    return path if path.is_file() else None


def measure_mediapipe(
    video_path: str | Path | None = None,
    model_path: str | Path | None = None,
    image_mode_frames: int = 50,
) -> dict[str, Any]:
    """MediaPipe cost in ms per frame and frames per second on a real video.

    ``video_path`` defaults to the fixtures' ``asl_hand.25fps.mp4``; when there is none the result
    is ``{"available": False, "reason": ...}``. Figures: ``video_ms_per_frame`` (mean, median,
    p95), ``video_fps``, ``image_ms_per_frame`` (first ``image_mode_frames`` frames),
    ``decode_ms_per_frame``, ``hand_found_fraction`` and, with golden landmarks, ``golden``.
    """
    path = Path(video_path) if video_path is not None else default_video_path()
    if path is None or not path.is_file():
        return {"available": False, "reason": f"no video at {path or FIXTURE_VIDEO}"}
    video = _time_tracker(path, "video", model_path, None)
    image = _time_tracker(path, "image", model_path, image_mode_frames)
    video_ms = video.detect_ms
    result: dict[str, Any] = {
        "available": True,
        "video": path.name,
        "frames": len(video_ms),
        "image_size_px": list(video.size_px),
        "decode_ms_per_frame": float(np.mean(video.decode_ms)) if len(video_ms) else 0.0,
        "video_ms_per_frame": _summary(video_ms),
        "video_fps": 1000.0 / float(np.mean(video_ms)) if len(video_ms) else 0.0,
        "image_ms_per_frame": _summary(image.detect_ms),
        "hand_found_fraction": float(np.mean([p is not None for p in video.points_px]))
        if video.points_px
        else 0.0,
    }
    golden = path.with_name(path.name.split(".")[0] + GOLDEN_SUFFIX)
    if golden.is_file():
        result["golden"] = golden_agreement(video.points_px, golden)
    return result


@dataclass(frozen=True)
class _Timing:
    decode_ms: npt.NDArray[np.float64]
    detect_ms: npt.NDArray[np.float64]
    points_px: list[npt.NDArray[np.float64] | None]
    size_px: tuple[int, int]


def _time_tracker(
    path: Path, mode: str, model_path: str | Path | None, max_frames: int | None
) -> _Timing:
    decode_ms: list[float] = []
    detect_ms: list[float] = []
    points: list[npt.NDArray[np.float64] | None] = []
    size_px = (0, 0)
    running_mode: RunningMode = "video" if mode == "video" else "image"
    with HandTracker(model_path, running_mode=running_mode) as tracker, VideoSource(path) as video:
        frames = iter(video)
        while max_frames is None or len(detect_ms) < max_frames:
            start = time.perf_counter()
            item = next(frames, None)
            if item is None:
                break
            decoded = time.perf_counter()
            frame = tracker.detect(item[1], item[0])
            detect_ms.append(1000.0 * (time.perf_counter() - decoded))
            decode_ms.append(1000.0 * (decoded - start))
            points.append(frame.hands[0].landmarks_px[:, :2] if frame.hands else None)
            size_px = (item[1].shape[1], item[1].shape[0])
    return _Timing(np.array(decode_ms), np.array(detect_ms), points, size_px)


def _summary(times_ms: npt.NDArray[np.float64]) -> dict[str, float]:
    if len(times_ms) == 0:
        return {"mean": 0.0, "median": 0.0, "p95": 0.0}
    return {
        "mean": float(np.mean(times_ms)),
        "median": float(np.median(times_ms)),
        "p95": float(np.percentile(times_ms, 95)),
    }


def golden_agreement(
    points_px: list[npt.NDArray[np.float64] | None], golden_path: Path
) -> dict[str, float]:
    """Mean landmark error (px) per frame against golden ``[[x_px, y_px, z], ... 21]`` frames."""
    golden = json.loads(golden_path.read_text())
    n = min(len(golden), len(points_px))
    errors = np.full(n, np.inf)
    for i in range(n):
        found = points_px[i]
        if found is not None:
            expected = np.asarray(golden[i], dtype=float)[:, :2]
            errors[i] = float(np.linalg.norm(found - expected, axis=1).mean())
    finite = errors[np.isfinite(errors)]
    return {
        "frames": float(n),
        "tolerance_px": GOLDEN_TOLERANCE_PX,
        "fraction_within_tolerance": float(np.mean(errors < GOLDEN_TOLERANCE_PX)) if n else 0.0,
        "mean_error_px": float(finite.mean()) if len(finite) else float("inf"),
        "median_error_px": float(np.median(finite)) if len(finite) else float("inf"),
    }


def format_mediapipe(result: dict[str, Any]) -> str:
    """One paragraph of text for a :func:`measure_mediapipe` result."""
    if not result.get("available"):
        return f"MediaPipe cost: not measured ({result.get('reason', 'unknown reason')})"
    video, image = result["video_ms_per_frame"], result["image_ms_per_frame"]
    width_px, height_px = result["image_size_px"]
    lines = [
        f"MediaPipe on {result['video']} ({result['frames']} frames, {width_px}x{height_px} px):",
        f"  VIDEO mode {video['mean']:.1f} ms/frame mean, median {video['median']:.1f}, "
        f"p95 {video['p95']:.1f} -> {result['video_fps']:.1f} fps",
        f"  IMAGE mode {image['mean']:.1f} ms/frame mean, median {image['median']:.1f}",
        f"  decoding {result['decode_ms_per_frame']:.1f} ms/frame; "
        f"hand found in {100 * result['hand_found_fraction']:.1f} % of frames",
    ]
    golden = result.get("golden")
    if golden:
        lines.append(
            f"  vs golden landmarks: {100 * golden['fraction_within_tolerance']:.1f} % of frames "
            f"within {golden['tolerance_px']:.0f} px mean error "
            f"(mean {golden['mean_error_px']:.2f} px, median {golden['median_error_px']:.2f} px)"
        )
    return "\n".join(lines)
