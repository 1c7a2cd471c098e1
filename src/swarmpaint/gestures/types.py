"""The closed set of gestures (docs/gestures.md) and a classified hand."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: the command line imports this module and stays numpy-free
    import numpy as np
    import numpy.typing as npt


class Gesture(StrEnum):
    """The eight command gestures of the paper, plus ``NONE`` for every other hand shape."""

    ONE = "one"
    TWO = "two"
    THREE = "three"
    FOUR = "four"
    FIVE = "five"
    OKAY = "okay"
    ROCK = "rock"
    THUMBS_UP = "thumbs_up"
    NONE = "none"


GESTURES: tuple[Gesture, ...] = tuple(Gesture)
"""Class order used by models and confusion matrices."""


@dataclass(frozen=True)
class GestureEstimate:
    """A classifier's verdict on one hand: the gesture (``NONE`` when rejected) and probabilities."""

    gesture: Gesture
    confidence: float
    probabilities: npt.NDArray[np.float64]
    """Shape ``(len(GESTURES),)`` in :data:`GESTURES` order."""
