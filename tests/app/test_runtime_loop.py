"""The run loop: frame scheduling, actions, publishing, camera loss, hand choice."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from swarmpaint.app.operator_runs import make_fleet
from swarmpaint.app.runtime import (
    Runtime,
    ScheduledFrames,
    ThreadedFrames,
    pick_hand,
    prioritised,
)
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.session import Mode
from swarmpaint.vehicles.clock import SimClock


def _hand(gesture: Gesture, t_s: float, palm_px: float = 100.0, x_px: float = 320.0):
    lm = pose_landmarks(gesture, (x_px, 240.0), palm_px, seed=3)
    return HandObservation(lm, Handedness.RIGHT, 640, 480, t_s)


def _frames(gesture: Gesture | None, t0_s: float, t1_s: float, fps: float = 30.0) -> list[Frame]:
    ts = np.arange(t0_s, t1_s, 1.0 / fps)
    return [Frame(float(t), () if gesture is None else (_hand(gesture, float(t)),)) for t in ts]


class FakeScreen:
    def __init__(self, actions: list[dict[str, Any]] | None = None) -> None:
        self.snapshots: list[dict[str, Any]] = []
        self.pending = list(actions or [])

    def publish(self, snapshot: dict[str, Any]) -> None:
        self.snapshots.append(snapshot)

    def actions(self) -> list[dict[str, Any]]:
        out, self.pending = self.pending, []
        return out


def _run(frames, seconds, screen=None, cfg=None, camera_warning=lambda: None):
    cfg = cfg or Config()
    with make_fleet(cfg) as fleet:
        rt = Runtime(
            cfg,
            fleet,
            ScheduledFrames(frames),
            SimClock(),
            publisher=screen,
            camera_warning=camera_warning,
        )
        result = rt.run(max_duration_s=seconds)
    return rt, result


def test_scheduled_frames_come_out_on_their_timestamps_shifted_to_start():
    frames = [Frame(10.0), Frame(10.5), Frame(11.0)]
    feed = ScheduledFrames(frames, start_s=2.0)
    assert feed.poll(1.99) == []
    assert [f.timestamp_s for f in feed.poll(2.5)] == [2.0, 2.5]
    assert not feed.exhausted
    assert [f.timestamp_s for f in feed.poll(100.0)] == [3.0]
    assert feed.exhausted
    assert feed.end_s == 3.0


def test_recorded_thumbs_up_is_classified_and_takes_off():
    frames = _frames(Gesture.THUMBS_UP, 0.0, 2.0) + _frames(None, 2.0, 6.0)
    rt, result = _run(frames, 6.0)
    assert [c.name for c in result.commands] == ["take_off"]
    assert result.commands[0].t_s == pytest.approx(1.0, abs=0.25)
    assert result.frames == len(frames)
    assert rt.session.mode == Mode.HOVER


def test_a_none_hand_does_nothing():
    frames = _frames(Gesture.NONE, 0.0, 1.0) + _frames(None, 1.0, 3.0)
    _, result = _run(frames, 3.0)
    assert result.commands == []


def test_operator_actions_are_applied_and_snapshots_published_at_the_rate():
    screen = FakeScreen([{"type": "take_off"}, {"type": "bogus"}])
    _, result = _run([], 2.0, screen)
    assert [(c.name, c.source) for c in result.commands] == [("take_off", "operator")]
    assert len(screen.snapshots) == pytest.approx(40, abs=1)
    last = screen.snapshots[-1]
    assert last["phase"] == "taking_off"
    assert any("bad action" in e for e in last["events"])


def test_emergency_action_overrides_a_held_gesture():
    frames = _frames(Gesture.THUMBS_UP, 0.0, 10.0)
    cfg = Config()
    with make_fleet(cfg) as fleet:
        rt = Runtime(cfg, fleet, ScheduledFrames(frames), SimClock())

        class Screen(FakeScreen):
            def actions(self):
                return [{"type": "emergency_land"}] if abs(rt.t_s - 3.0) < 0.01 else []

        rt.publisher = Screen()
        result = rt.run(max_duration_s=10.0)
        assert not fleet.state.airborne.any()
    assert [(c.name, c.source) for c in result.commands] == [
        ("take_off", "gesture"),
        ("emergency_land", "operator"),
    ]
    assert rt.session.mode == Mode.LANDED


def test_a_burst_of_mouse_paths_cannot_hold_an_emergency_landing_back():
    """A tick's emergency landing is applied before its other actions, and of its mouse paths
    only the newest is processed (each replaces the one before; a long one takes up to a
    second): a page's burst of paths held an emergency landing back for 6-9 s."""
    path = lambda x: {"type": "mouse_path", "points_px": [[x, 100.0, 0.0], [x, 200.0, 1.0]]}  # noqa: E731
    burst = [path(100.0), {"type": "land"}, path(200.0), {"type": "emergency_land"}, path(300.0)]
    assert prioritised(burst) == [burst[3], burst[1], burst[4]]
    assert prioritised([path(1.0)]) == [path(1.0)]
    assert prioritised([]) == []


def test_camera_snapshot_scales_landmarks_to_the_screen():
    cfg = Config()
    obs = HandObservation(
        pose_landmarks(Gesture.FIVE, (640.0, 360.0), 150.0, image_size_px=(1280, 720)),
        Handedness.LEFT,
        1280,
        720,
        0.0,
    )
    screen = FakeScreen()
    _run([Frame(0.0, (obs,))], 0.2, screen, cfg)
    hands = screen.snapshots[-1]["camera"]["hands"]
    assert hands[0]["handedness"] == "left"
    lm = np.array(hands[0]["landmarks_px"])
    assert lm.shape == (21, 2)
    palm = lm[[0, 5, 9, 13, 17]].mean(axis=0)
    assert palm == pytest.approx([320.0, 240.0], abs=0.5)
    assert screen.snapshots[-1]["camera"]["width_px"] == 640


def test_frames_stopping_counts_as_a_lost_hand():
    frames = _frames(Gesture.FIVE, 0.0, 1.0)
    cfg = Config()
    with make_fleet(cfg) as fleet:
        rt = Runtime(cfg, fleet, ScheduledFrames(frames), SimClock())
        rt.run(max_duration_s=frames[-1].timestamp_s + 0.1)
        assert not rt.session.hand_lost
        rt_t = rt.t_s
        for k in range(1, 30):
            rt.tick(rt_t + k * 0.02)
            if rt.session.hand_lost:
                break
        lost_after = rt.t_s - frames[-1].timestamp_s
    assert lost_after <= cfg.gestures.hand_lost_s + 0.02 + 1e-9


def test_pick_hand_takes_the_largest_palm():
    small, big = _hand(Gesture.ONE, 0.0, 60.0, 200.0), _hand(Gesture.TWO, 0.0, 120.0, 450.0)
    assert pick_hand(Frame(0.0, (small, big))) is big
    assert pick_hand(Frame(0.0)) is None


def test_threaded_frames_deliver_and_report_a_lost_camera():
    started = threading.Event()

    def produce(stop, put):
        put(Frame(0.1))
        put(Frame(0.2))
        started.set()
        raise DeviceError("camera 0 stopped delivering images")

    feed = ThreadedFrames(produce)
    feed.open()
    assert started.wait(5.0)
    feed.close()
    assert [f.timestamp_s for f in feed.poll(0.0)] == [0.1, 0.2]
    assert feed.exhausted
    assert isinstance(feed.error, DeviceError)


def test_camera_warning_reaches_the_snapshot():
    screen = FakeScreen()
    _run([], 0.2, screen, camera_warning=lambda: "no camera: none at index 0")
    assert "no camera: none at index 0" in screen.snapshots[-1]["status"]["warnings"]
