"""``swarmpaint run --record``: the live landmark stream saved line by line as it comes."""

from __future__ import annotations

import gzip
import threading
import zlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from swarmpaint.app import operator_runs
from swarmpaint.app.cli import main
from swarmpaint.app.operator_runs import camera_producer, live_recording_meta
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError, InputDataError, OutputError
from swarmpaint.perception.recording import RecordingWriter, read_recording
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.vehicles.clock import WallClock

N_FRAMES = 12
PERIOD_S = 0.04


class VideoCapture:
    """A fake OpenCV camera capture that delivers the given images, then fails (camera unplugged)."""

    def __init__(self, images: list[npt.NDArray[np.uint8]]) -> None:
        self.images = list(images)
        self.released = False

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return True

    def set(self, prop: int, value: float) -> bool:
        return True

    def read(self) -> tuple[bool, npt.NDArray[np.uint8] | None]:
        if not self.images:
            return False, None
        return True, self.images.pop(0)

    def release(self) -> None:
        self.released = True


class StepClock:
    """Every reading is ``PERIOD_S`` later than the previous one."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def now_s(self) -> float:
        self.t_s += PERIOD_S
        return self.t_s

    def wait_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, t_s)


def _video_images(fixtures_dir: Path, n: int) -> list[npt.NDArray[np.uint8]]:
    capture = cv2.VideoCapture(str(fixtures_dir / "video" / "asl_hand.25fps.mp4"))
    images = []
    while len(images) < n:
        ok, image = capture.read()
        assert ok
        images.append(np.asarray(image, dtype=np.uint8))
    capture.release()
    return images


def test_camera_stream_is_recorded_up_to_the_lost_camera(
    fixtures_dir: Path, hand_model_path: Path, tmp_path: Path
) -> None:
    cfg = Config().replace("gestures", mirror=False)
    fake = VideoCapture(_video_images(fixtures_dir, N_FRAMES))
    path = tmp_path / "live.jsonl.gz"
    delivered: list[Frame] = []
    with RecordingWriter(path, live_recording_meta(cfg, 3)) as writer:
        produce = camera_producer(
            cfg,
            3,
            StepClock(),
            record=writer.write,
            capture_factory=lambda index: fake,
            model_path=hand_model_path,
        )
        with pytest.raises(DeviceError, match="camera 3 stopped delivering"):
            produce(threading.Event(), delivered.append)
    assert fake.released
    meta, frames = read_recording(path)
    assert meta["source"] == "camera"
    assert meta["camera_index"] == 3
    assert meta["mirror"] is False
    assert len(frames) == len(delivered) == N_FRAMES
    times_s = [f.timestamp_s for f in frames]
    assert times_s == [f.timestamp_s for f in delivered]
    assert np.all(np.diff(times_s) > 0)
    assert sum(1 for f in frames if f.hands) >= N_FRAMES - 1
    for saved, live in zip(frames, delivered, strict=True):
        assert live.image_bgr is not None
        assert saved.image_bgr is None
        for a, b in zip(saved.hands, live.hands, strict=True):
            np.testing.assert_array_equal(a.landmarks_norm, b.landmarks_norm)
            assert a.handedness == b.handedness


def _frame(t_s: float) -> Frame:
    landmarks = np.linspace(0.1, 0.9, 63).reshape(21, 3)
    hand = HandObservation(landmarks, Handedness.RIGHT, 640, 480, t_s)
    return Frame(t_s, (hand,))


@pytest.mark.parametrize("name", ["open.jsonl", "open.jsonl.gz"])
def test_every_written_frame_is_on_disk_before_close(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    writer = RecordingWriter(path, {"source": "camera"}).open()
    for k in range(5):
        writer.write(_frame(0.1 * k))
    assert not path.exists()  # it gets its name only when complete
    data = path.with_name(name + ".partial").read_bytes()  # as a crash would leave it
    if name.endswith(".gz"):
        data = zlib.decompressobj(wbits=31).decompress(data)  # no gzip trailer yet
    lines = data.decode().splitlines()
    assert len(lines) == 6
    writer.close()
    meta, frames = read_recording(path)
    assert meta == {"source": "camera"}
    assert [f.timestamp_s for f in frames] == [0.1 * k for k in range(5)]
    np.testing.assert_array_equal(
        frames[4].hands[0].landmarks_norm, _frame(0).hands[0].landmarks_norm
    )
    assert not path.with_name(name + ".partial").exists()
    if name.endswith(".gz"):
        assert gzip.decompress(path.read_bytes()).decode().splitlines() == lines


def test_writer_refuses_bad_use(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="is a file, expected a folder"):
        RecordingWriter(blocker / "r.jsonl", {}).open()
    writer = RecordingWriter(tmp_path / "r.jsonl", {})
    with pytest.raises(InputDataError, match="not open for writing"):
        writer.write(_frame(0.0))
    with writer:
        writer.write(_frame(1.0))
        with pytest.raises(InputDataError, match=r"before 1\.0 s"):
            writer.write(_frame(0.5))
    with pytest.raises(InputDataError, match="not open for writing"):
        writer.write(_frame(2.0))
    writer.close()  # a second close does nothing
    assert [f.timestamp_s for f in read_recording(tmp_path / "r.jsonl")[1]] == [1.0]


def test_run_passes_record_to_the_live_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[dict[str, Any]] = []

    def fake_serve(*args: Any, **kwargs: Any) -> int:
        calls.append(kwargs)
        return 0

    monkeypatch.setattr(operator_runs, "serve", fake_serve)  # run imports it when it runs
    assert main(["run", "--no-browser", "--camera", "1", "--record", "s.jsonl.gz"]) == 0
    assert main(["run", "--no-browser"]) == 0
    assert [(c["camera_index"], c["record"]) for c in calls] == [(1, "s.jsonl.gz"), (0, None)]


def test_ctrl_c_in_the_live_loop_still_closes_the_recording(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    written = threading.Event()

    def producer(*args: Any, record: Any = None, **kwargs: Any) -> Any:
        def produce(stop: threading.Event, put: Any) -> None:
            for k in range(3):
                record(_frame(0.1 * k))
                put(_frame(0.1 * k))
            written.set()
            stop.wait(10.0)

        return produce

    class InterruptedRuntime:
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            pass

        def run(self) -> None:
            assert written.wait(10.0)
            raise KeyboardInterrupt

    monkeypatch.setattr(operator_runs, "camera_producer", producer)
    monkeypatch.setattr(operator_runs, "Runtime", InterruptedRuntime)
    path = tmp_path / "session.jsonl.gz"
    said: list[str] = []
    with pytest.raises(KeyboardInterrupt):
        operator_runs._serve_camera(Config(), 0, WallClock(), Publisher(), said.append, path)
    assert said == [f"recorded 3 frames to {path}"]
    meta, frames = read_recording(path)  # a complete gzip file: the writer was closed
    assert meta["source"] == "camera"
    assert [f.timestamp_s for f in frames] == [0.0, 0.1, 0.2]


class Publisher:
    """An operator screen that nobody looks at."""

    def publish(self, snapshot: dict[str, Any]) -> None:
        pass

    def actions(self) -> list[dict[str, Any]]:
        return []
