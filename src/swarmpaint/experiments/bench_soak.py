"""``swarmpaint bench soak``: a simulated hour of a live session, to show memory and latency flat.

The whole pipeline runs as in ``swarmpaint run``: hand frames at 30 frames/s through the shipped
gesture classifier, the stabilizer, the operator session, the simulated fleet and the mission
recorder, with a snapshot for the operator screen serialized at 20 Hz, on a simulated clock (as
fast as the CPU allows). The hand is the bundled demo's synthetic hand, its script played over and
over: take off, clear the path (five), draw a square, fly it, triangle formation moved, turned and
spread by hand, land; each round also holds one degenerate hand frame (all landmarks equal), which
the loop must drop and go on.

Every ``--sample-minutes`` of simulated time it notes the resident set size of the process, the
number of Python memory blocks in use (``sys.getallocatedblocks``: objects kept) and, with
``--tracemalloc``, the memory traced by :mod:`tracemalloc` (Python and numpy allocations still
alive). Growth is measured from the first sample (after the plot trace filled and every cache
warmed) to the last: a loop that keeps something per tick grows without end, a bounded one stays
flat. Loop latency is the wall time of each control tick (p50, p99, max; the first tick, which
loads the gesture model, is left out). Tracing every allocation makes the loop about five times
slower, so tracemalloc is off unless asked for, and the latency it prints then is not a normal
run's.

The run loop itself lives in the app (which no lower stage may import): ``swarmpaint bench``
passes it in as ``args.pipeline``, a factory with the signature of
:class:`swarmpaint.app.runtime.Runtime`.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import logging
import math
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config, load, number_type
from swarmpaint.experiments.make_demo_recording import Segment, demo_script, render
from swarmpaint.experiments.report import PATHS_KEPT, MissionRecorder, trace_capacity
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Frame
from swarmpaint.session import OperatorSession
from swarmpaint.session.session import COMMAND_HISTORY, EVENTS_KEPT
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.vehicles.clock import SimClock
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DESCRIPTION = (
    "a simulated hour of hand input through the whole live pipeline: memory growth and loop latency"
)
GOAL_GROWTH_PCT = 5.0
"""Memory may grow at most this much from the first sample to the last [%]."""
GAP_S = 6.0
"""No hand between two rounds of the script [s], so the swarm is down before the next take-off."""
PUBLISH_HZ = 20.0
"""Snapshots serialized per second of simulated time, as for the operator screen."""


class SoakResult(Protocol):
    """What the soak reads of a finished run (:class:`swarmpaint.app.runtime.RunResult`)."""

    @property
    def frames(self) -> int: ...
    @property
    def dropped_frames(self) -> int: ...
    @property
    def recorder(self) -> MissionRecorder: ...
    @property
    def session(self) -> OperatorSession: ...


class SoakLoop(Protocol):
    """The run loop (:class:`swarmpaint.app.runtime.Runtime`)."""

    def run(
        self, until: Callable[[Any], bool] | None = None, max_duration_s: float | None = None
    ) -> SoakResult: ...


Pipeline = Callable[..., SoakLoop]
"""``pipeline(cfg, fleet, feed, clock, publisher=..., publish_hz=...)`` builds the run loop."""


def soak_script() -> list[Segment]:
    """One round: the demo script with the path cleared (five) before it is drawn anew."""
    script = demo_script()
    at = next(i for i, s in enumerate(script) if s.gesture is Gesture.ONE) + 1
    return [*script[:at], Segment("clear the path (five)", 1.2, Gesture.FIVE), *script[at:]]


def soak_round(fps: float = 30.0) -> list[Frame]:
    """The frames of one round at ``fps``; the first hand-less frame after the take-off gesture
    holds a degenerate hand (all landmarks equal)."""
    frames = render(soak_script(), fps)
    first_hand = next(i for i, f in enumerate(frames) if f.hands)
    k = next(i for i in range(first_hand, len(frames)) if not frames[i].hands)
    template = frames[first_hand].hands[0]
    bad = dataclasses.replace(
        template, landmarks_norm=np.full((21, 3), 0.5), timestamp_s=frames[k].timestamp_s
    )
    frames[k] = dataclasses.replace(frames[k], hands=(bad,))
    return frames


class LoopedFrames:
    """A frame list played round after round without end, ``gap_s`` apart (a FrameFeed)."""

    def __init__(self, frames: list[Frame], gap_s: float = GAP_S, start_s: float = 0.5) -> None:
        self.frames = frames
        self.round_s = frames[-1].timestamp_s - frames[0].timestamp_s + gap_s
        self.start_s = start_s
        self.rounds = 0
        self._next = 0

    def poll(self, t_s: float) -> list[Frame]:
        """Frames due by ``t_s``, re-stamped on the loop's time axis."""
        out: list[Frame] = []
        while True:
            frame = self.frames[self._next]
            due = self.start_s + self.rounds * self.round_s + frame.timestamp_s
            if due > t_s + 1e-9:
                return out
            hands = tuple(dataclasses.replace(h, timestamp_s=due) for h in frame.hands)
            out.append(dataclasses.replace(frame, timestamp_s=due, hands=hands))
            self._next += 1
            if self._next == len(self.frames):
                self._next, self.rounds = 0, self.rounds + 1

    @property
    def exhausted(self) -> bool:
        """Never: the script plays on."""
        return False


class SerializingScreen:
    """An operator screen that serializes every snapshot, all as JSON (the server's
    ``/api/snapshot`` form; pages get a binary frame, which costs less), and keeps only the size
    of the latest one."""

    def __init__(self) -> None:
        self.snapshots = 0
        self.last_bytes = 0

    def publish(self, snapshot: dict[str, Any]) -> None:
        """Serialize one snapshot."""
        text = json.dumps(snapshot, allow_nan=False, separators=(",", ":"), default=_listed)
        self.last_bytes = len(text)
        self.snapshots += 1

    def actions(self) -> list[dict[str, Any]]:
        """No screen actions: the hand does everything."""
        return []


def _listed(value: Any) -> Any:
    """numpy arrays (the snapshot's drone positions) as lists, for ``json.dumps``."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def rss_mb() -> float:
    """Resident set size of this process now [MB] (the peak where /proc is missing)."""
    statm = Path("/proc/self/statm")
    if statm.is_file():
        pages = int(statm.read_text(encoding="ascii").split()[1])
        return pages * resource.getpagesize() / 1e6
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


@dataclasses.dataclass
class _Monitor:
    """Called after every tick: notes its wall time and, at each sample time, the memory."""

    dt_s: float
    sample_s: float
    ticks: int
    trace: bool
    latencies_s: npt.NDArray[np.float64] = dataclasses.field(init=False)
    samples: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    done: int = 0
    """Ticks seen so far."""
    _last: float = 0.0

    def __post_init__(self) -> None:
        self.latencies_s = np.zeros(self.ticks + 1)
        self._last = time.perf_counter()

    def __call__(self, _runtime: Any) -> bool:
        now = time.perf_counter()
        self.latencies_s[min(self.done, self.ticks)] = now - self._last
        self.done += 1
        sim_s = self.done * self.dt_s
        if sim_s + 1e-9 >= (len(self.samples) + 1) * self.sample_s:
            self.samples.append(self._memory(sim_s))
        self._last = time.perf_counter()
        return False

    def _memory(self, sim_s: float) -> dict[str, Any]:
        gc.collect()
        traced = tracemalloc.get_traced_memory()[0] / 1e6 if self.trace else None
        return {
            "sim_minutes": round(sim_s / 60.0, 2),
            "rss_mb": round(rss_mb(), 2),
            "python_blocks": sys.getallocatedblocks(),
            "traced_mb": None if traced is None else round(traced, 3),
        }


@contextmanager
def _quiet_logs() -> Iterator[None]:
    """The soak's own warnings (one dropped frame per round) are counted, not printed."""
    logger = logging.getLogger("swarmpaint")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def soak(
    cfg: Config,
    minutes: float,
    pipeline: Pipeline,
    sample_minutes: float = 5.0,
    trace_memory: bool = False,
) -> tuple[dict[str, Any], SoakResult]:
    """Run the pipeline for ``minutes`` of simulated time; the figures and the run's result."""
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    ticks = math.ceil(minutes * 60.0 / dt_s - 1e-9)
    monitor = _Monitor(dt_s, sample_minutes * 60.0, ticks, trace_memory)
    screen = SerializingScreen()
    feed = LoopedFrames(soak_round())
    if trace_memory:
        tracemalloc.start()
    started = time.perf_counter()
    try:
        sim = QuadrotorSimulator(cfg.swarm.n_drones, cfg.vehicle, cfg.zone)
        with _quiet_logs(), Fleet(sim, cfg) as fleet:
            loop = pipeline(cfg, fleet, feed, SimClock(), publisher=screen, publish_hz=PUBLISH_HZ)
            result = loop.run(until=monitor, max_duration_s=ticks * dt_s)
    finally:
        if trace_memory:
            tracemalloc.stop()
    wall_s = time.perf_counter() - started
    figures = _figures(cfg, minutes, monitor, wall_s, result)
    figures.update(rounds=feed.rounds, snapshots=screen.snapshots, snapshot_bytes=screen.last_bytes)
    return figures, result


def retained_counts(result: SoakResult) -> dict[str, int]:
    """How many items each thing kept for the report holds now (each has a fixed cap)."""
    session = result.session
    return {
        "trace_ticks": result.recorder.retained_ticks,
        "paths": len(result.recorder.finish().paths_m),
        "commands": len(session.commands),
        "events": len(session.events),
    }


def retained_caps(cfg: Config) -> dict[str, int]:
    """The cap of each count in :func:`retained_counts`."""
    return {
        "trace_ticks": trace_capacity(cfg.swarm.n_drones),
        "paths": PATHS_KEPT,
        "commands": COMMAND_HISTORY,
        "events": EVENTS_KEPT,
    }


def _figures(
    cfg: Config, minutes: float, monitor: _Monitor, wall_s: float, result: SoakResult
) -> dict[str, Any]:
    ticks = monitor.done
    lat_ms = 1e3 * monitor.latencies_s[1:ticks]
    samples = monitor.samples
    return {
        "simulated_minutes": minutes,
        "drones": cfg.swarm.n_drones,
        "control_rate_hz": cfg.swarm.control_rate_hz,
        "ticks": ticks,
        "frames": result.frames,
        "dropped_frames": result.dropped_frames,
        "commands": result.session.commands_total,
        "wall_s": round(wall_s, 1),
        "speed_x_real_time": round(minutes * 60.0 / max(wall_s, 1e-9), 1),
        "latency_ms": {
            "p50": round(float(np.percentile(lat_ms, 50)), 3),
            "p99": round(float(np.percentile(lat_ms, 99)), 3),
            "max": round(float(lat_ms.max()), 3),
        },
        "tracemalloc": monitor.trace,
        "samples": samples,
        "rss_growth_pct": _growth(samples, "rss_mb"),
        "python_blocks_growth_pct": _growth(samples, "python_blocks"),
        "traced_growth_pct": _growth(samples, "traced_mb"),
        "goal_growth_pct": GOAL_GROWTH_PCT,
        "retained": retained_counts(result),
        "retained_caps": retained_caps(cfg),
    }


def _growth(samples: list[dict[str, Any]], key: str) -> float | None:
    """Growth from the first sample to the last [%]; None with fewer than two samples."""
    values = [s[key] for s in samples]
    if len(values) < 2 or any(v is None for v in values):
        return None
    return round(100.0 * float(values[-1] - values[0]) / float(values[0]), 2)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument(
        "--minutes",
        type=number_type(float, 0.1, 24 * 60.0),
        default=60.0,
        help="simulated minutes (default 60)",
    )
    parser.add_argument(
        "--sample-minutes",
        type=number_type(float, 0.05, 24 * 60.0),
        default=5.0,
        help="simulated minutes between memory samples (default 5)",
    )
    parser.add_argument(
        "--drones", type=number_type(int, 1, 100_000), default=None, help="swarm.n_drones"
    )
    parser.add_argument("--config", metavar="FILE", help="TOML configuration file")
    parser.add_argument(
        "--tracemalloc",
        action="store_true",
        help="also trace every allocation (about 5 x slower; the latency is then not a normal run's)",
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the soak (``args.pipeline``: the app's run loop)."""
    cfg = load(args.config)
    if args.drones is not None:
        cfg = cfg.replace("swarm", n_drones=args.drones)
    figures, _ = soak(cfg, args.minutes, args.pipeline, args.sample_minutes, args.tracemalloc)
    return figures


def format_text(result: dict[str, Any]) -> str:
    """The figures as a short report."""
    lat = result["latency_ms"]
    lines = [
        f"soak: {result['simulated_minutes']:g} simulated minutes, {result['drones']} drones at "
        f"{result['control_rate_hz']:g} Hz, {result['frames']} hand frames at 30 frames/s "
        f"({result['rounds']} rounds of the script, {result['commands']} commands, "
        f"{result['dropped_frames']} bad frames dropped)",
        f"wall time {result['wall_s']:.1f} s ({result['speed_x_real_time']:g} x real time), "
        f"tracemalloc {'on' if result['tracemalloc'] else 'off'}",
        f"{'minute':>8} {'RSS MB':>8} {'Python blocks':>14} {'traced MB':>10}",
    ]
    lines += [
        f"{s['sim_minutes']:8.1f} {s['rss_mb']:8.1f} {s['python_blocks']:14d} "
        f"{'-' if s['traced_mb'] is None else format(s['traced_mb'], '.2f'):>10}"
        for s in result["samples"]
    ]
    goal = result["goal_growth_pct"]
    lines += [
        f"growth from the first sample to the last: RSS {_pct(result['rss_growth_pct'])}, "
        f"Python blocks {_pct(result['python_blocks_growth_pct'])}, "
        f"traced {_pct(result['traced_growth_pct'])} (goal < {goal:g} %)",
        f"loop latency per tick: p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms, "
        f"max {lat['max']:.2f} ms",
        "kept for the report (count / cap): "
        + ", ".join(
            f"{k} {v} / {result['retained_caps'][k]}" for k, v in result["retained"].items()
        ),
    ]
    return "\n".join(lines)


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:+.2f} %"
