"""MediaPipe hand tracking: 21 landmarks and handedness per hand per frame (paper III.B).

:class:`HandTracker` wraps the MediaPipe Tasks API ``HandLandmarker`` (IMAGE or VIDEO running
mode) and turns its result into a :class:`~swarmpaint.perception.types.Frame` of
:class:`~swarmpaint.perception.types.HandObservation`.

Handedness. SwarmPaint's :class:`Handedness` is always the person's actual hand. The two MediaPipe
APIs label the same image differently:

* the Tasks API (used here) labels a hand as it is in an unmirrored image, as a camera looking at
  the person sees it (checked on the real fixture photos against the hand's geometric chirality);
* the legacy ``mp.solutions.hands`` API assumes a mirrored (selfie) image, so on an unmirrored
  image its label is the other hand.

:func:`true_handedness` converts either API's label. With ``mirror=True`` the tracker flips every
camera image left-right before detection (the selfie view, in which the operator's right hand is on
the right of the screen); landmarks are then in the flipped image's pixels and the labels are
swapped back, so left and right stay the person's true hands.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError, ModelError
from swarmpaint.perception.hand_model import resolve_model_path
from swarmpaint.perception.types import N_LANDMARKS, Frame, Handedness, HandObservation

log = logging.getLogger(__name__)

RunningMode = Literal["video", "image"]
LabelConvention = Literal["tasks", "legacy"]


def true_handedness(label: str, *, convention: LabelConvention, image_mirrored: bool) -> Handedness:
    """The person's actual hand from a MediaPipe handedness label ("Left"/"Right").

    ``convention`` says which API produced the label, ``image_mirrored`` whether the image it saw
    was flipped left-right (selfie view).
    """
    try:
        raw = Handedness(label.strip().lower())
    except ValueError as exc:
        raise InputDataError(f"handedness label {label!r} is neither 'Left' nor 'Right'") from exc
    swap = image_mirrored if convention == "tasks" else not image_mirrored
    return other_hand(raw) if swap else raw


def other_hand(hand: Handedness) -> Handedness:
    """The opposite hand."""
    return Handedness.LEFT if hand is Handedness.RIGHT else Handedness.RIGHT


class HandTracker:
    """MediaPipe hand landmarks for a stream of BGR images.

    ``running_mode="video"`` tracks hands between frames (faster; timestamps must increase),
    ``"image"`` detects every frame from scratch. ``min_confidence`` is used for palm detection,
    hand presence and tracking alike. Use as a context manager or call :meth:`open` /
    :meth:`close`.
    """

    def __init__(
        self,
        model_path: str | Path | None = None,
        running_mode: RunningMode = "video",
        max_hands: int = 2,
        mirror: bool = False,
        min_confidence: float = 0.5,
    ) -> None:
        self.model_path = model_path
        self.running_mode = running_mode
        self.max_hands = max_hands
        self.mirror = mirror
        self.min_confidence = min_confidence
        self._landmarker: Any = None
        self._resolved: Path | None = None
        self._last_timestamp_ms = -1

    def open(self) -> HandTracker:
        """Load the model (see :func:`resolve_model_path`) and start MediaPipe."""
        if self._landmarker is not None:
            return self
        self._check_settings()
        from mediapipe.tasks.python import BaseOptions, vision

        path = self._resolved = resolve_model_path(self.model_path)
        mode = {"video": vision.RunningMode.VIDEO, "image": vision.RunningMode.IMAGE}
        options = vision.HandLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(path)),
            running_mode=mode[self.running_mode],
            num_hands=self.max_hands,
            min_hand_detection_confidence=self.min_confidence,
            min_hand_presence_confidence=self.min_confidence,
            min_tracking_confidence=self.min_confidence,
        )
        try:
            self._landmarker = vision.HandLandmarker.create_from_options(options)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"MediaPipe could not load the hand model {path}: {exc}") from exc
        self._last_timestamp_ms = -1
        log.info("hand tracker open: %s, %s mode, mirror=%s", path, self.running_mode, self.mirror)
        return self

    def _check_settings(self) -> None:
        if self.running_mode not in ("video", "image"):
            raise InputDataError(f"running_mode {self.running_mode!r}: use 'video' or 'image'")
        if not 1 <= self.max_hands <= 10:
            raise InputDataError(f"max_hands={self.max_hands}: use 1 to 10")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise InputDataError(f"min_confidence={self.min_confidence}: use 0 to 1")

    def close(self) -> None:
        """Stop MediaPipe; the tracker can be opened again."""
        if self._landmarker is not None:
            landmarker, self._landmarker = self._landmarker, None
            try:
                landmarker.close()
            except RuntimeError as exc:  # a graph that failed to run fails to close too
                log.debug("MediaPipe hand tracker closed with an error: %s", exc)

    def __enter__(self) -> HandTracker:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def detect(self, image_bgr: npt.NDArray[np.uint8], timestamp_s: float) -> Frame:
        """The hands in one BGR image taken at ``timestamp_s``.

        The returned frame carries the image the landmarks refer to (flipped when ``mirror``).
        """
        if self._landmarker is None:
            raise ModelError("HandTracker.detect called before open(); use `with HandTracker()`")
        image = _checked_image(image_bgr)
        if self.mirror:
            image = np.ascontiguousarray(image[:, ::-1])
        try:
            result = self._run(image, timestamp_s)
        except RuntimeError as exc:  # a bundle whose networks MediaPipe loads but cannot run
            raise ModelError(
                f"MediaPipe could not run the hand model {self._resolved}: "
                f"{' '.join(str(exc).split())[:200]}; rebuild it with `swarmpaint hand-model build`"
            ) from None
        height_px, width_px = image.shape[:2]
        hands = tuple(
            self._observation(lm, hd, wl, width_px, height_px, timestamp_s)
            for lm, hd, wl in zip(
                result.hand_landmarks, result.handedness, result.hand_world_landmarks, strict=True
            )
        )
        return Frame(timestamp_s=timestamp_s, hands=hands, image_bgr=image)

    def _run(self, image_bgr: npt.NDArray[np.uint8], timestamp_s: float) -> Any:
        import mediapipe as mp

        rgb = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2RGB)
        mp_image = mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)
        if self.running_mode == "image":
            return self._landmarker.detect(mp_image)
        timestamp_ms = round(timestamp_s * 1000.0)
        if timestamp_ms < self._last_timestamp_ms:
            raise InputDataError(
                f"frame timestamp {timestamp_s:.3f} s is earlier than the previous frame's; in "
                "video mode timestamps must increase (use running_mode='image' for unrelated images)"
            )
        timestamp_ms = max(timestamp_ms, self._last_timestamp_ms + 1)
        self._last_timestamp_ms = timestamp_ms
        return self._landmarker.detect_for_video(mp_image, timestamp_ms)

    def _observation(
        self,
        landmarks: Any,
        handedness: Any,
        world: Any,
        width_px: int,
        height_px: int,
        timestamp_s: float,
    ) -> HandObservation:
        best = handedness[0]
        label = best.category_name or best.display_name
        return HandObservation(
            landmarks_norm=_points(landmarks),
            handedness=true_handedness(label, convention="tasks", image_mirrored=self.mirror),
            image_width_px=width_px,
            image_height_px=height_px,
            timestamp_s=timestamp_s,
            handedness_score=float(best.score),
            world_landmarks_m=_points(world),
        )


def track(
    tracker: HandTracker, images: Iterable[tuple[float, npt.NDArray[np.uint8]]]
) -> Iterator[Frame]:
    """The frames of ``(timestamp_s, image_bgr)`` pairs from any source, through an open tracker."""
    for timestamp_s, image_bgr in images:
        yield tracker.detect(image_bgr, timestamp_s)


def _points(landmarks: Any) -> npt.NDArray[np.float64]:
    points = np.array([(p.x, p.y, p.z) for p in landmarks], dtype=np.float64)
    if points.shape != (N_LANDMARKS, 3):
        raise ModelError(f"MediaPipe returned {points.shape} landmarks, expected (21, 3)")
    return points


def _checked_image(image_bgr: Any) -> npt.NDArray[np.uint8]:
    image = np.asarray(image_bgr)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputDataError(
            f"expected a BGR image of shape (height, width, 3) and dtype uint8, got "
            f"{image.shape} {image.dtype}"
        )
    return np.ascontiguousarray(image)
