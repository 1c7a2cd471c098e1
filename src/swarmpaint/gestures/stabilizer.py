"""Temporal gesture stabilizer: per-frame estimates in, one steady gesture out (docs/gestures.md).

Class probabilities are smoothed with a time-based exponential moving average (time constant
``cfg.smoothing_s``, so the result does not depend on the frame rate). The stable gesture changes
with hysteresis: a gesture is entered when its smoothed probability reaches ``cfg.min_confidence``
and kept while it stays at or above ``cfg.leave_confidence``; any change must be proposed on
``cfg.confirm_updates`` consecutive updates, so a single-frame flicker never changes it. When the
hand is missing for longer than ``cfg.hand_lost_s`` the state resets to "no hand" (``NONE``,
``hand_present = False``); shorter drop-outs keep the current gesture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.config import GestureConfig
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.gestures.types import GESTURES, Gesture, GestureEstimate

_NONE = GESTURES.index(Gesture.NONE)


@dataclass(frozen=True)
class StableGesture:
    """The steady gesture: what it is, its smoothed probability, and for how long it has held."""

    gesture: Gesture
    confidence: float
    held_s: float
    """Seconds since the stable gesture last changed."""
    hand_present: bool


class GestureStabilizer:
    """Smooths :class:`GestureEstimate` streams into :class:`StableGesture` with hysteresis."""

    def __init__(self, cfg: GestureConfig | None = None) -> None:
        self.cfg = cfg or GestureConfig()
        if self.cfg.leave_confidence > self.cfg.min_confidence:
            raise ConfigError(
                f"gestures.leave_confidence = {self.cfg.leave_confidence} must not exceed "
                f"gestures.min_confidence = {self.cfg.min_confidence} (hysteresis)"
            )
        self.reset()

    def reset(self) -> None:
        """Forget everything: no hand, ``NONE``."""
        self._probs: npt.NDArray[np.float64] | None = None
        self._stable = Gesture.NONE
        self._since_s: float | None = None
        self._last_t_s: float | None = None
        self._last_hand_s: float | None = None
        self._candidate = Gesture.NONE
        self._count = 0

    @property
    def probabilities(self) -> npt.NDArray[np.float64] | None:
        """Smoothed probabilities (9,) in :data:`GESTURES` order; None without a hand."""
        return None if self._probs is None else self._probs.copy()

    def update(self, estimate: GestureEstimate | None, t_s: float) -> StableGesture:
        """Feed one frame's estimate (None: no hand in the frame) taken at ``t_s``."""
        if self._last_t_s is not None and t_s < self._last_t_s:
            raise InputDataError(
                f"time went backwards ({t_s} s after {self._last_t_s} s); call reset() first"
            )
        dt_s = 0.0 if self._last_t_s is None else t_s - self._last_t_s
        self._last_t_s = t_s
        if self._since_s is None:
            self._since_s = t_s
        if estimate is None:
            return self._no_hand(t_s)
        self._last_hand_s = t_s
        self._smooth(np.asarray(estimate.probabilities, float), dt_s)
        self._decide(t_s)
        return self._state(t_s, hand_present=True)

    def _no_hand(self, t_s: float) -> StableGesture:
        lost = self._last_hand_s is None or t_s - self._last_hand_s > self.cfg.hand_lost_s
        if not lost:
            return self._state(t_s, hand_present=True)
        if self._probs is not None or self._stable is not Gesture.NONE:
            self._probs, self._candidate, self._count = None, Gesture.NONE, 0
            self._change(Gesture.NONE, t_s)
        return StableGesture(Gesture.NONE, 0.0, self._held_s(t_s), False)

    def _smooth(self, probs: npt.NDArray[np.float64], dt_s: float) -> None:
        if probs.shape != (len(GESTURES),) or not np.isfinite(probs).all():
            raise InputDataError(f"probabilities of shape {probs.shape}: expected 9 finite values")
        if self._probs is None or self.cfg.smoothing_s == 0.0:
            self._probs = probs.copy()
            return
        a = 1.0 - math.exp(-dt_s / self.cfg.smoothing_s)
        self._probs = (1.0 - a) * self._probs + a * probs

    def _target(self) -> Gesture:
        """What the thresholds say the stable gesture should be now."""
        assert self._probs is not None
        p = self._probs
        if (
            self._stable is not Gesture.NONE
            and p[GESTURES.index(self._stable)] >= self.cfg.leave_confidence
        ):
            return self._stable
        best = int(np.argmax(p))
        if best != _NONE and p[best] >= self.cfg.min_confidence:
            return GESTURES[best]
        return Gesture.NONE

    def _decide(self, t_s: float) -> None:
        target = self._target()
        if target is self._stable:
            self._candidate, self._count = target, 0
            return
        self._count = self._count + 1 if target is self._candidate else 1
        self._candidate = target
        if self._count >= self.cfg.confirm_updates:
            self._change(target, t_s)

    def _change(self, gesture: Gesture, t_s: float) -> None:
        self._stable, self._since_s, self._count = gesture, t_s, 0

    def _state(self, t_s: float, hand_present: bool) -> StableGesture:
        conf = 0.0 if self._probs is None else float(self._probs[GESTURES.index(self._stable)])
        return StableGesture(self._stable, conf, self._held_s(t_s), hand_present)

    def _held_s(self, t_s: float) -> float:
        return 0.0 if self._since_s is None else t_s - self._since_s
