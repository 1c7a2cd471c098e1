"""The operator screen's Calibrate button: adapt the gesture model to the operator, live.

The same schedule and rules as ``swarmpaint calibrate``
(:mod:`swarmpaint.gestures.calibration`): every chosen command gesture, then relaxed ``none``
hands, is announced, given a lead-in, then recorded. The run loop feeds each frame's operator
hand to :meth:`LiveCalibration.feed` with its loop time; when the schedule ends the recorded
hands are labelled (:func:`~swarmpaint.gestures.calibration.collect`) and the output layers
are fitted in a worker thread (:func:`~swarmpaint.gestures.calibration.calibrate` takes
seconds of CPU), so that neither the run loop nor the operator screen waits for it. An
accepted model is saved atomically (``GestureClassifier.save``) by the worker and then handed
to the run loop (:meth:`LiveCalibration.take_model`), which swaps it in between two frames.

Memory is bounded: at most :data:`MAX_RATE_HZ` hands per second of recording are kept, and the
schedule has a fixed length. A cancelled calibration changes nothing: its hands are dropped and
a fit still running is discarded unsaved.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError, SwarmPaintError
from swarmpaint.gestures import calibration
from swarmpaint.gestures.calibration import MIN_HANDS, Calibration, Step, step_at
from swarmpaint.gestures.classifier import GestureClassifier
from swarmpaint.gestures.types import COMMAND_GESTURES, Gesture

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

MAX_RATE_HZ = 60.0
"""Most hands kept per second of recording (a faster camera's extra frames are skipped)."""


class Stage(StrEnum):
    """Where a calibration is: recording the gestures, fitting, or one of its outcomes."""

    RECORDING = "recording"
    ADAPTING = "adapting"
    ACCEPTED = "accepted"
    REFUSED = "refused"
    FAILED = "failed"
    """Too few hands seen, or the model could not be saved: nothing changed."""


FINISHED = frozenset({Stage.ACCEPTED, Stage.REFUSED, Stage.FAILED})


@dataclass(frozen=True)
class Outcome:
    """What the worker thread found: the calibration (None when it failed), where the model was
    saved (accepted only), and the one-line message for the operator."""

    stage: Stage
    message: str
    result: Calibration | None = None
    saved_to: Path | None = None


class LiveCalibration:
    """One calibration started at loop time ``start_s`` [s] for ``gestures`` (command gestures).

    ``model`` is the model flown now; ``out`` where an accepted model is saved;
    ``min_confidence`` the rejection threshold both models are judged at.
    """

    def __init__(
        self,
        model: GestureClassifier,
        start_s: float,
        out: str | Path,
        min_confidence: float,
        gestures: Sequence[Gesture] = COMMAND_GESTURES,
    ) -> None:
        self.model = model
        self.start_s = start_s
        self.out = Path(out)
        self.min_confidence = min_confidence
        self.steps: tuple[Step, ...] = calibration.schedule(gestures=gestures)
        self.stage = Stage.RECORDING
        self.hand_seen = False
        """Whether the latest frame showed a hand."""
        self._hands: list[tuple[float, FloatArray]] = []
        self._counts = {s.name: 0 for s in self.steps}
        self._last_kept_s = -np.inf
        self._lock = threading.Lock()
        self._cancelled = False
        self._committing = False
        self._outcome: Outcome | None = None
        self._model_taken = False
        self._worker: threading.Thread | None = None

    @property
    def duration_s(self) -> float:
        """Length of the whole recording schedule [s]."""
        return self.steps[-1].end_s

    @property
    def recording(self) -> bool:
        """True while the gestures are being recorded (the session then ignores gestures)."""
        return self.stage == Stage.RECORDING

    @property
    def finished(self) -> bool:
        """True once accepted, refused or failed."""
        return self.stage in FINISHED

    @property
    def outcome(self) -> Outcome | None:
        """The finished calibration's outcome (None before)."""
        return self._outcome if self.finished else None

    def feed(self, t_s: float, landmarks_px: FloatArray | None) -> None:
        """One frame at loop time ``t_s`` [s]: the operator's hand (21, k) or None."""
        if not self.recording:
            return
        self.hand_seen = landmarks_px is not None
        rel_s = t_s - self.start_s
        step = step_at(self.steps, rel_s)
        if step is None or landmarks_px is None or rel_s < step.record_s:
            return
        if rel_s - self._last_kept_s < 1.0 / MAX_RATE_HZ - 1e-9:
            return
        self._last_kept_s = rel_s
        self._hands.append((rel_s, np.asarray(landmarks_px, dtype=float)[:, :2].copy()))
        self._counts[step.name] += 1

    def advance(self, t_s: float) -> Outcome | None:
        """At loop time ``t_s``: end the recording when the schedule is over (start the fit),
        and pick up the worker's outcome when it is there; returns the outcome once, when the
        calibration has just finished."""
        if self.recording and t_s - self.start_s >= self.duration_s:
            self._end_recording()
        with self._lock:
            outcome = self._outcome
        if outcome is None or self.finished:
            return None
        self.stage = outcome.stage
        log.info("calibration %s: %s", outcome.stage, outcome.message)
        return outcome

    def take_model(self) -> GestureClassifier | None:
        """The accepted model, once (the run loop swaps it in); None otherwise."""
        outcome = self.outcome
        if outcome is None or outcome.stage != Stage.ACCEPTED or self._model_taken:
            return None
        assert outcome.result is not None
        self._model_taken = True
        return outcome.result.model

    def cancel(self) -> bool:
        """Stop recording or fitting with nothing changed; False when too late (saving now,
        or already finished)."""
        with self._lock:
            if self._committing or self.finished:
                return False
            self._cancelled = True
        self._hands.clear()
        return True

    def join(self, timeout_s: float | None = None) -> None:
        """Wait for the worker thread (tests, shutdown)."""
        if self._worker is not None:
            self._worker.join(timeout_s)

    def _end_recording(self) -> None:
        hands, self._hands = self._hands, []
        try:
            recorded = calibration.collect(self.steps, hands)
        except InputDataError as exc:
            self.stage = Stage.ADAPTING
            self._outcome = Outcome(Stage.FAILED, f"{exc}; the model is unchanged")
            return
        self.stage = Stage.ADAPTING
        self._worker = threading.Thread(
            target=self._work, args=(recorded,), name="swarmpaint-calibrate", daemon=True
        )
        self._worker.start()

    def _work(self, recorded: Any) -> None:
        """The worker thread: fit, judge and (accepted) save; the outcome goes to the loop."""
        try:
            outcome = self._fit_and_save(recorded)
        except Exception as exc:  # the run goes on; the operator sees why
            log.exception("calibration failed")
            outcome = Outcome(Stage.FAILED, f"calibration failed: {exc}; the model is unchanged")
        if outcome is not None:
            with self._lock:
                self._outcome = outcome

    def _fit_and_save(self, recorded: Any) -> Outcome | None:
        result = calibration.calibrate(self.model, recorded, self.min_confidence)
        with self._lock:
            if self._cancelled:
                return None
            self._committing = True
        if not result.accepted:
            return Outcome(Stage.REFUSED, f"calibration refused: {result.reason}", result)
        try:
            path = result.save(self.out, recorded)
        except SwarmPaintError as exc:
            return Outcome(Stage.FAILED, f"{exc}; the model is unchanged", result)
        text = f"calibration accepted: {result.reason}; personal model saved to {path}"
        return Outcome(Stage.ACCEPTED, text, result, path)

    def snapshot(self, t_s: float) -> dict[str, Any]:
        """The operator screen's ``calibration`` field at loop time ``t_s`` [s]."""
        snap: dict[str, Any] = {
            "stage": str(self.stage),
            "gestures": [s.name for s in self.steps],
            "hands": dict(self._counts),
            "min_hands": MIN_HANDS,
        }
        if self.recording:
            snap.update(self._prompt(t_s - self.start_s))
        outcome = self.outcome
        if outcome is not None:
            snap.update(_outcome_snapshot(outcome))
            snap["missing"] = [g for g, n in self._counts.items() if n < MIN_HANDS]
        return snap

    def _prompt(self, rel_s: float) -> dict[str, Any]:
        """The gesture to show now, the countdown and progress of its lead-in or recording
        (``phase`` ``get_ready`` or ``hold``), and the whole calibration's progress."""
        step = step_at(self.steps, rel_s) or self.steps[-1]
        k = self.steps.index(step)
        holding = rel_s >= step.record_s
        from_s, until_s = (step.record_s, step.end_s) if holding else (step.start_s, step.record_s)
        return {
            "gesture": step.gesture.value,
            "way": step.way,
            "step": k + 1,
            "steps": len(self.steps),
            "next": self.steps[k + 1].name if k + 1 < len(self.steps) else None,
            "phase": "hold" if holding else "get_ready",
            "left_s": round(max(until_s - rel_s, 0.0), 2),
            "step_progress": _share(rel_s - from_s, until_s - from_s),
            "progress": _share(rel_s, self.duration_s),
            "hand_seen": self.hand_seen,
        }


def _share(part: float, whole: float) -> float:
    return round(min(max(part / whole, 0.0), 1.0), 4) if whole > 0 else 1.0


def _outcome_snapshot(outcome: Outcome) -> dict[str, Any]:
    snap: dict[str, Any] = {
        "message": outcome.message,
        "saved_to": None if outcome.saved_to is None else str(outcome.saved_to),
    }
    result = outcome.result
    if result is not None:
        snap["accepted"] = result.accepted
        snap["reason"] = result.reason
        snap["table"] = [
            {"gesture": g, "hands": n, "before": result.before[g], "after": result.after[g]}
            for g, n in result.held_back.items()
        ]
    return snap
