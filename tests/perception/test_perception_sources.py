"""Image sources: the real video and photos, missing files, and a missing or lost camera."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.perception.sources import CameraSource, ImageSource, VideoSource


class FakeCapture:
    """Stands in for ``cv2.VideoCapture``: delivers ``n_images`` frames, then fails."""

    def __init__(self, opened: bool = True, n_images: int = 3) -> None:
        self.opened = opened
        self.n_images = n_images
        self.released = False
        self.props: dict[int, float] = {}

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return self.opened

    def set(self, prop: int, value: float) -> bool:
        self.props[prop] = value
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.n_images == 0:
            return False, None
        self.n_images -= 1
        return True, np.full((4, 6, 3), self.n_images, np.uint8)

    def release(self) -> None:
        self.released = True


def test_missing_camera_names_the_index_and_suggests_fixes() -> None:
    with pytest.raises(DeviceError, match=r"no camera at index 97.*--camera N.*swarmpaint demo"):
        CameraSource(97).open()


def test_fake_camera_frames_use_the_clock_and_sizes_are_requested() -> None:
    capture = FakeCapture(n_images=3)
    ticks = iter([10.0, 10.5, 11.0, 11.5])
    source = CameraSource(
        2,
        width_px=1280,
        height_px=720,
        clock=lambda: next(ticks),
        capture_factory=lambda i: capture,
    )
    got = []

    def consume() -> None:
        with source:
            for t_s, image in source:
                got.append((t_s, int(image[0, 0, 0])))

    with pytest.raises(DeviceError, match="camera 2 stopped"):
        consume()
    assert got == [(0.5, 2), (1.0, 1), (1.5, 0)]
    assert capture.props == {cv2.CAP_PROP_FRAME_WIDTH: 1280, cv2.CAP_PROP_FRAME_HEIGHT: 720}
    assert capture.released


def test_camera_that_does_not_open_is_released() -> None:
    capture = FakeCapture(opened=False)
    with pytest.raises(DeviceError, match="index 5"):
        CameraSource(5, capture_factory=lambda i: capture).open()
    assert capture.released


@pytest.mark.fixtures
def test_video_source_reads_every_frame_timed_by_the_file(fixtures_dir: Path) -> None:
    source = VideoSource(fixtures_dir / "video" / "asl_hand.25fps.mp4")
    count, last_t_s, shape = 0, -1.0, None
    for t_s, image in source:  # opens and closes itself
        assert t_s > last_t_s
        last_t_s, shape, count = t_s, image.shape, count + 1
    assert count == 325
    assert last_t_s == pytest.approx(324 / 25.0)
    assert shape == (1080, 620, 3)
    assert source.fps_hz == pytest.approx(25.0)


@pytest.mark.fixtures
def test_image_source_yields_the_photo_once(fixtures_dir: Path) -> None:
    frames = list(ImageSource(fixtures_dir / "photos" / "hands.jpg"))
    assert len(frames) == 1
    t_s, image = frames[0]
    assert t_s == 0.0
    assert image.shape == (382, 720, 3)
    assert image.dtype == np.uint8


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match="does not exist"):
        VideoSource(tmp_path / "none.mp4").open()
    with pytest.raises(InputDataError, match="does not exist"):
        ImageSource(tmp_path / "none.jpg").open()
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(b"not an image at all")
    with pytest.raises(InputDataError, match="not an image"):
        ImageSource(junk).open()
    with pytest.raises(InputDataError, match="not a video"):
        VideoSource(junk).open()


def test_a_huge_photo_is_refused_before_it_is_decoded(tmp_path: Path, png_claiming: Any) -> None:
    path = tmp_path / "bomb.png"
    path.write_bytes(png_claiming(12_000, 10_000))
    with pytest.raises(InputDataError, match=r"bomb.png is too large \(12000 x 10000 px\)"):
        ImageSource(path).open()


def test_an_empty_image_and_frames_too_long_for_mediapipe_are_refused(tmp_path: Path) -> None:
    """MediaPipe aborts the process on a side of 32 767 px; OpenCV raised on 0 bytes."""
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(InputDataError, match=r"empty.png is empty \(0 bytes\)"):
        ImageSource(tmp_path / "empty.png").open()
    cv2.imwrite(str(tmp_path / "strip.png"), np.zeros((2, 20000), np.uint8))
    with pytest.raises(InputDataError, match=r"strip.png has frames of 20000 x 2 px; .* 16384 px"):
        ImageSource(tmp_path / "strip.png").open()
    video = cv2.VideoWriter(
        str(tmp_path / "tall.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 5, (2, 20000)
    )
    video.write(np.zeros((20000, 2, 3), np.uint8))
    video.release()
    with pytest.raises(InputDataError, match=r"tall.avi has frames of 2 x 20000 px"):
        VideoSource(tmp_path / "tall.avi").open()


def test_image_source_round_trip(tmp_path: Path) -> None:
    image = np.random.default_rng(1).integers(0, 255, (30, 40, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "x.png"), image)
    with ImageSource(tmp_path / "x.png") as source:
        ((t_s, read),) = list(source)
        assert t_s == 0.0
        ((_, again),) = list(source)  # an open source can be read again
    np.testing.assert_array_equal(read, image)
    np.testing.assert_array_equal(again, image)
