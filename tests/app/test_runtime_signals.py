"""SIGTERM and SIGHUP stop a run as Ctrl-C does: the loop ends, the fleet lands, the recording is
closed (a valid file that replays) and the run is reported."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.app.operator_runs import make_fleet
from swarmpaint.app.runtime import Runtime, ScheduledFrames, summary_line
from swarmpaint.app.ticks import TickRecord
from swarmpaint.config import Config
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.recording import read_recording
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.signals import Interrupted, signals_deferred, stop_on_signals
from swarmpaint.vehicles.clock import SimClock

ROOT = Path(__file__).resolve().parents[2]
GUARD_S = 120.0
"""Longest wait for a line from the subprocess: a guard against a hang, not a pace."""


class SignalAt:
    """An operator screen that sends this process ``signum`` at loop time ``t_s`` (and again
    one tick later, which must then be ignored)."""

    def __init__(self, runtime_ref: list[Runtime], signum: int, t_s: float) -> None:
        self.runtime_ref, self.signum, self.t_s = runtime_ref, signum, t_s
        self.sent = 0

    def publish(self, snapshot: dict[str, Any]) -> None:
        pass

    def actions(self) -> list[dict[str, Any]]:
        if self.runtime_ref[0].t_s + 1e-9 >= self.t_s and self.sent == 0:
            self.sent += 1
            os.kill(os.getpid(), self.signum)
        return []


def _thumbs_up(t0_s: float, t1_s: float) -> list[Frame]:
    lm = pose_landmarks(Gesture.THUMBS_UP, (320.0, 240.0), 100.0, seed=3)
    ts = np.arange(t0_s, t1_s, 1 / 30)
    return [
        Frame(float(t), (HandObservation(lm, Handedness.RIGHT, 640, 480, float(t)),)) for t in ts
    ]


def test_a_signal_before_the_first_tick_is_an_interruption_not_an_empty_run() -> None:
    """A Ctrl-C just before the first control tick ended `demo --headless` with "error: no
    fleet state was recorded", status 2, instead of "interrupted"."""
    cfg = Config()
    ref: list[Runtime] = []
    with stop_on_signals(), make_fleet(cfg) as fleet:
        runtime = Runtime(cfg, fleet, ScheduledFrames(_thumbs_up(0.0, 20.0)), SimClock())
        ref.append(runtime)
        runtime.publisher = SignalAt(ref, signal.SIGTERM, 0.0)
        with pytest.raises(Interrupted) as info:
            runtime.run(max_duration_s=30.0)
    assert info.value.signal_name == "SIGTERM"
    assert runtime.recorder is not None
    assert runtime.recorder.retained_ticks == 0


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_ends_the_run_loop_and_a_second_one_is_only_logged(signum: int) -> None:
    cfg = Config()
    before = signal.getsignal(signum)
    ref: list[Runtime] = []
    with stop_on_signals(), make_fleet(cfg) as fleet:
        runtime = Runtime(cfg, fleet, ScheduledFrames(_thumbs_up(0.0, 20.0)), SimClock())
        ref.append(runtime)
        runtime.publisher = SignalAt(ref, signum, 6.0)
        result = runtime.run(max_duration_s=30.0)
        assert fleet.state.airborne.any()  # up when the signal came
        os.kill(os.getpid(), signum)  # a second one, while the fleet block lands: only logged
    assert signal.getsignal(signum) is before
    name = signal.Signals(signum).name
    assert result.stopped_by == name
    assert result.duration_s == pytest.approx(6.0, abs=0.05)
    assert [c.name for c in result.commands] == ["take_off"]
    assert summary_line(result).startswith(f"stopped by {name} after 6.0 s: 1 command, ")


def _deferred_block(done: list[str]) -> None:
    with signals_deferred():
        signal.raise_signal(signal.SIGTERM)  # runs the handler before it returns
        done.append("the rest of the block")
    done.append("after the block")


def test_a_signal_in_a_deferred_block_stops_where_the_block_ends() -> None:
    done: list[str] = []
    with stop_on_signals(), pytest.raises(Interrupted, match="SIGTERM"):
        _deferred_block(done)
    assert done == ["the rest of the block"]


class Ticks:
    """A listener that keeps the loop time of every tick it is given, and sends this process
    SIGTERM while it takes the tick at ``signal_s`` (None: never)."""

    def __init__(self, signal_s: float | None = None) -> None:
        self.signal_s = signal_s
        self.t_s: list[float] = []

    def on_tick(self, tick: TickRecord) -> None:
        self.t_s.append(tick.t_s)
        if self.signal_s is not None and abs(tick.t_s - self.signal_s) < 1e-9:
            signal.raise_signal(signal.SIGTERM)


def test_a_signal_while_a_tick_is_written_still_gives_that_tick_to_every_listener() -> None:
    """A recording stopped by a signal holds whole ticks: the signal came while the first
    listener took the tick at 6 s, and the second listener (a recorder) still gets it."""
    cfg = Config()
    first, second = Ticks(signal_s=6.0), Ticks()
    with stop_on_signals(), make_fleet(cfg) as fleet:
        frames = ScheduledFrames(_thumbs_up(0.0, 20.0))
        runtime = Runtime(cfg, fleet, frames, SimClock(), listeners=(first, second))
        result = runtime.run(max_duration_s=30.0)
    assert result.stopped_by == "SIGTERM"
    assert second.t_s[-1] == pytest.approx(6.0)
    assert len(second.t_s) == round(6.0 * cfg.swarm.control_rate_hz) + 1
    assert result.recorder.stats.ticks == len(second.t_s)  # the report holds that tick too


def _lines(stream: Any) -> queue.Queue[str | None]:
    lines: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        for line in stream:
            lines.put(line.rstrip("\n"))
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return lines


def _wait_for(lines: queue.Queue[str | None], needle: str, seen: list[str]) -> str:
    while True:
        line = lines.get(timeout=GUARD_S)
        assert line is not None, f"the process ended before printing {needle!r}: {seen}"
        seen.append(line)
        if needle in line:
            return line


def test_sigterm_on_a_live_run_closes_a_recording_that_replays(
    fixtures_dir: Path, hand_model_path: Path, tmp_path: Path
) -> None:
    video = fixtures_dir / "video" / "asl_hand.25fps.mp4"
    out = tmp_path / "session.jsonl.gz"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "swarmpaint.app.cli", "run", "--no-browser", "--port", "0"]
    process = subprocess.Popen(
        [*command, "--camera", str(video), "--record", str(out), "--drones", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    seen: list[str] = []
    try:
        lines = _lines(process.stdout)
        _wait_for(lines, "http://", seen)  # serving: the run loop is running
        ended = _wait_for(lines, "ended after", seen)  # every frame of the video is recorded
        n_frames = int(ended.split("ended after ")[1].split()[0])
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=GUARD_S) == 0, seen
        while (line := lines.get(timeout=GUARD_S)) is not None:
            seen.append(line)
    finally:
        if process.poll() is None:
            process.kill()
    assert any(line.startswith("stopped by SIGTERM after") for line in seen), seen
    assert f"recorded {n_frames} frames to {out}" in seen
    assert n_frames > 300
    meta, frames = read_recording(out)
    assert meta["source"] == "camera"
    assert len(frames) == n_frames
    assert sum(1 for f in frames if f.hands) > n_frames // 2
    report_dir = tmp_path / "replay"
    replay = subprocess.run(
        [sys.executable, "-m", "swarmpaint.app.cli", "demo", "--headless", "--recording", str(out),
         "--out", str(report_dir)],
        capture_output=True, text=True, env=env, timeout=GUARD_S, check=False,
    )  # fmt: skip
    assert replay.returncode == 0, replay.stdout + replay.stderr
    report = json.loads((report_dir / "report.json").read_text(encoding="utf-8"))
    assert report["frames"] == n_frames
