"""Messages of the perception stage: one hand's landmarks in one frame, and a frame's hands."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import numpy.typing as npt

N_LANDMARKS = 21
"""MediaPipe hand landmarks: 0 wrist, 1-4 thumb, 5-8 index, 9-12 middle, 13-16 ring, 17-20 little."""

MAX_COORDINATE = 1e6
"""Largest landmark coordinate a file may hold, in whatever unit it uses (image units, pixels,
metres). A camera gives nothing near it; a larger one is damage, and would overflow the squares
that features and pixel conversions take."""


class Handedness(StrEnum):
    """Which hand of the person it is (not how it appears in a mirrored image)."""

    LEFT = "left"
    RIGHT = "right"


@dataclass(frozen=True)
class HandObservation:
    """One hand in one frame.

    ``landmarks_norm`` is ``(21, 3)``: x and y in image units (0..1, x right, y down), z relative
    depth in the same scale as x (MediaPipe's convention, wrist ~0, negative towards the camera).
    ``landmarks_px`` is the same in pixels: ``x * width_px``, ``y * height_px``, ``z * width_px``.
    """

    landmarks_norm: npt.NDArray[np.float64]
    handedness: Handedness
    image_width_px: int
    image_height_px: int
    timestamp_s: float
    handedness_score: float = 1.0
    world_landmarks_m: npt.NDArray[np.float64] | None = None

    @property
    def landmarks_px(self) -> npt.NDArray[np.float64]:
        """Landmarks in pixels, ``(21, 3)``; z scaled by the image width."""
        scale = np.array([self.image_width_px, self.image_height_px, self.image_width_px], float)
        return np.asarray(self.landmarks_norm * scale, dtype=np.float64)


@dataclass(frozen=True)
class Frame:
    """Everything perception saw at one instant: zero or more hands, optionally the image."""

    timestamp_s: float
    hands: tuple[HandObservation, ...] = ()
    image_bgr: npt.NDArray[np.uint8] | None = field(default=None, repr=False, compare=False)
