"""Image sources for hand tracking: a webcam, a video file, a still image (paper III.B).

Every source yields ``(timestamp_s, image_bgr)`` pairs: ``image_bgr`` a ``(height, width, 3)`` uint8
BGR array as OpenCV reads it, ``timestamp_s`` seconds since the first frame (camera: from the
injected clock; video: from the file's own timing; image: 0). Sources open their device or file in
:meth:`open` / ``__enter__``; iterating a source that is not open opens it and closes it at the end.
Landmark recordings, which replay hands without images, are in :mod:`.recording`.
"""

from __future__ import annotations

import logging
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, Self

import cv2
import numpy as np
import numpy.typing as npt

from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.files import check_image_header, check_input_file, read_bytes

log = logging.getLogger(__name__)

TimedImage = tuple[float, npt.NDArray[np.uint8]]
"""One image and when it was taken: ``(timestamp_s, image_bgr)``."""


class ImageStream(Protocol):
    """What every image source offers."""

    def open(self) -> Any:
        """Open the device or file."""

    def close(self) -> None:
        """Release the device or file."""

    def __iter__(self) -> Iterator[TimedImage]:
        """``(timestamp_s, image_bgr)`` pairs."""


class _OpenCloseIter(ABC):
    """Context manager and open-on-iterate behaviour shared by the sources."""

    _is_open = False

    @abstractmethod
    def open(self) -> Self:
        """Open the device or file."""

    @abstractmethod
    def close(self) -> None:
        """Release the device or file."""

    @abstractmethod
    def _frames(self) -> Iterator[TimedImage]:
        """The frames of an open source."""

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __iter__(self) -> Iterator[TimedImage]:
        if self._is_open:
            yield from self._frames()
            return
        with self:
            yield from self._frames()


class CameraSource(_OpenCloseIter):
    """A webcam through OpenCV, by device index; frames until :meth:`close` or a lost camera.

    ``width_px`` / ``height_px`` ask the camera for a resolution (it may pick another).
    ``capture_factory`` builds the capture object (``cv2.VideoCapture`` by default; tests inject
    a fake) and ``clock`` gives the time in seconds.
    """

    def __init__(
        self,
        index: int = 0,
        width_px: int | None = None,
        height_px: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        capture_factory: Callable[[int], Any] = cv2.VideoCapture,
    ) -> None:
        self.index = index
        self.width_px = width_px
        self.height_px = height_px
        self.clock = clock
        self.capture_factory = capture_factory
        self._capture: Any = None
        self._t0_s = 0.0

    def open(self) -> Self:
        """Open the camera; :class:`DeviceError` naming the index when there is none."""
        if self._is_open:
            return self
        capture = self.capture_factory(self.index)
        if capture is None or not capture.isOpened():
            if capture is not None:
                capture.release()
            raise DeviceError(
                f"no camera at index {self.index} (OpenCV could not open it): pick another with "
                "--camera N, or try `swarmpaint demo`, which needs no camera"
            )
        if self.width_px:
            capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.width_px)
        if self.height_px:
            capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height_px)
        self._capture, self._is_open, self._t0_s = capture, True, self.clock()
        log.info("camera %d open", self.index)
        return self

    def close(self) -> None:
        """Release the camera."""
        if self._capture is not None:
            self._capture.release()
        self._capture, self._is_open = None, False

    def _frames(self) -> Iterator[TimedImage]:
        while self._is_open:
            ok, image = self._capture.read()
            if not ok or image is None:
                raise DeviceError(f"camera {self.index} stopped delivering images (unplugged?)")
            yield self.clock() - self._t0_s, image


class VideoSource(_OpenCloseIter):
    """The frames of a video file, timed by the file (frame index / frame rate)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._capture: Any = None
        self._first: npt.NDArray[np.uint8] | None = None
        self.fps_hz = 0.0

    def open(self) -> Self:
        """Open the file; :class:`InputDataError` when it is missing or not a video."""
        if self._is_open:
            return self
        check_input_file(self.path, "video file")
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            capture.release()
            raise InputDataError(f"{self.path} is not a video OpenCV can read")
        ok, first = capture.read()
        if not ok or first is None:
            capture.release()
            raise InputDataError(f"{self.path} is not a video OpenCV can read (no frame decodes)")
        try:
            check_frame_size(first, self.path)
        except InputDataError:
            capture.release()
            raise
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        self.fps_hz = fps if np.isfinite(fps) and fps > 0 else 30.0
        self._capture, self._is_open = capture, True
        self._first = np.asarray(first, dtype=np.uint8)
        return self

    def close(self) -> None:
        """Close the file."""
        if self._capture is not None:
            self._capture.release()
        self._capture, self._first, self._is_open = None, None, False

    def _frames(self) -> Iterator[TimedImage]:
        index = 0
        if self._first is not None:
            yield 0.0, self._first
            self._first, index = None, 1
        while self._is_open:
            ok, image = self._capture.read()
            if not ok or image is None:
                return
            yield index / self.fps_hz, image
            index += 1


_JPEG_START, _JPEG_END = b"\xff\xd8", b"\xff\xd9"
_PNG_START, _PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


def check_image_complete(data: bytes, path: Path) -> None:
    """InputDataError when a JPEG or PNG file ends before its end marker (a cut-off download
    or copy): OpenCV would decode the part it has and grey out the rest without an error."""
    tail = data.rstrip(b"\x00\r\n\t ")
    cut = (data.startswith(_JPEG_START) and not tail.endswith(_JPEG_END)) or (
        data.startswith(_PNG_START) and not tail.endswith(_PNG_END)
    )
    if cut:
        raise InputDataError(
            f"image file {path} is truncated (it ends before its end marker); copy it again"
        )


MAX_FRAME_SIDE_PX = 16384
"""Longest side of an image or video frame given to MediaPipe: its hand detector aborts the
whole process, with no message, on a side of 32 767 px or more."""


def check_frame_size(image: npt.NDArray[Any], path: str | Path) -> None:
    """InputDataError for a frame with a side longer than :data:`MAX_FRAME_SIDE_PX`."""
    height, width = image.shape[:2]
    if max(height, width) > MAX_FRAME_SIDE_PX:
        raise InputDataError(
            f"{path} has frames of {width} x {height} px; SwarmPaint reads images and videos of "
            f"up to {MAX_FRAME_SIDE_PX} px a side: scale it down"
        )


class ImageSource(_OpenCloseIter):
    """One still image, yielded once at ``timestamp_s = 0``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._image: npt.NDArray[np.uint8] | None = None

    def open(self) -> Self:
        """Read the image; :class:`InputDataError` when it is missing or not an image."""
        if self._is_open:
            return self
        data = read_bytes(self.path, "image file")
        if not data:
            raise InputDataError(f"image file {self.path} is empty (0 bytes)")
        check_image_complete(data, self.path)
        check_image_header(data, "image file", self.path)
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise InputDataError(f"{self.path} is not an image OpenCV can read")
        check_frame_size(image, self.path)
        self._image, self._is_open = np.asarray(image, dtype=np.uint8), True
        return self

    def close(self) -> None:
        """Forget the image."""
        self._image, self._is_open = None, False

    def _frames(self) -> Iterator[TimedImage]:
        if self._image is not None:
            yield 0.0, self._image
