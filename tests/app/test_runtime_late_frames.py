"""A live camera's frames reach the loop late (stamped at capture, tracked, then queued): a frame
stamped before the loop last advanced the hand-lost clock must still be taken, never dropped."""

from __future__ import annotations

import numpy as np

from swarmpaint.app.operator_runs import make_fleet
from swarmpaint.app.runtime import Runtime
from swarmpaint.app.ticks import TickRecord
from swarmpaint.config import Config
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.vehicles.clock import SimClock


class LateFrames:
    """Frames released at given loop times, each keeping its (earlier) capture timestamp."""

    def __init__(self, arrivals: list[tuple[float, Frame]]) -> None:
        self.arrivals = arrivals

    def poll(self, t_s: float) -> list[Frame]:
        due = [f for arrive_s, f in self.arrivals if arrive_s <= t_s + 1e-9]
        self.arrivals = [(a, f) for a, f in self.arrivals if a > t_s + 1e-9]
        return due

    @property
    def exhausted(self) -> bool:
        return not self.arrivals


class Ticks:
    def __init__(self) -> None:
        self.records: list[TickRecord] = []

    def on_tick(self, tick: TickRecord) -> None:
        self.records.append(tick)


def _frame(t_s: float) -> Frame:
    lm = pose_landmarks(Gesture.FIVE, (320.0, 240.0), 100.0, seed=3)
    return Frame(t_s, (HandObservation(lm, Handedness.RIGHT, 640, 480, t_s),))


def test_a_frame_captured_before_the_hand_was_declared_lost_is_taken() -> None:
    cfg = Config()
    lost_s = cfg.gestures.hand_lost_s
    # The first frame at 0 s; the next one, captured at 0.1 s, is tracked so slowly that it
    # arrives only after the loop has declared the hand lost (at hand_lost_s); so does a third.
    arrivals = [(0.0, _frame(0.0)), (lost_s + 0.1, _frame(0.1)), (lost_s + 0.14, _frame(0.14))]
    ticks = Ticks()
    with make_fleet(cfg) as fleet:
        runtime = Runtime(cfg, fleet, LateFrames(arrivals), SimClock(), listeners=[ticks])
        result = runtime.run(max_duration_s=lost_s + 0.3)
    assert result.frames == 3
    assert result.dropped_frames == 0
    gestures = [g for t in ticks.records for g in t.gestures]
    assert len(gestures) == 3
    times = [g.t_s for g in gestures]
    assert times == sorted(times)
    assert np.all(np.diff(times) >= 0)
