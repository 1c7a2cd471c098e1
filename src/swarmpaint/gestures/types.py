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
COMMAND_GESTURES: tuple[Gesture, ...] = GESTURES[:-1]
"""The eight gestures that can command the swarm (every gesture but ``NONE``)."""


def command_gestures(names: object) -> tuple[Gesture, ...]:
    """A non-empty list of command gesture names (no repeats) as gestures, in the given order.

    Raises :class:`ValueError` with a one-line reason (the callers turn it into their own
    error: an argparse message, an action's error reply).
    """
    allowed = ", ".join(g.value for g in COMMAND_GESTURES)
    if not isinstance(names, list | tuple) or not 1 <= len(names) <= len(COMMAND_GESTURES):
        raise ValueError(f"give 1 to {len(COMMAND_GESTURES)} command gestures from {allowed}")
    values = {g.value for g in COMMAND_GESTURES}
    bad = [n for n in names if not isinstance(n, str) or n.strip().lower() not in values]
    if bad:
        shown = ", ".join(repr(n)[:30] for n in bad[:3])
        raise ValueError(f"{shown}: not a command gesture; use names from {allowed}")
    gestures = tuple(Gesture(n.strip().lower()) for n in names)
    if len(set(gestures)) != len(gestures):
        raise ValueError("a gesture is named twice; name each command gesture once")
    return gestures


@dataclass(frozen=True)
class GestureEstimate:
    """A classifier's verdict on one hand: the gesture (``NONE`` when rejected) and probabilities."""

    gesture: Gesture
    confidence: float
    probabilities: npt.NDArray[np.float64]
    """Shape ``(len(GESTURES),)`` in :data:`GESTURES` order."""
