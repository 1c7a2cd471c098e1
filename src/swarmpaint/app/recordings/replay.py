"""Replaying a recorded session: re-run from its hand observations, or play its fleet back.

Re-run (:func:`rerun`): the recorded frames go through the current classifier, stabilizer,
operator session and simulated fleet at the very ticks at which the recorded run consumed them
(``HandFrame.tick_s``), the recorded operator-screen actions at theirs, on a simulated clock
that starts at 0 as every run's does. With the same classifier and configuration the run is the
recorded one, tick for tick; with a new classifier it shows what that classifier would have
done with the same hand. :func:`compare` sets the commands and fleet phases of both side by
side. The fleet is always the simulator (a Crazyflie session re-runs in simulation). Not
re-run: a calibration started from the operator screen (it would write a personal model);
commands after it may differ. A cut recording is re-run up to its last complete message.

Fleet playback (:func:`play_fleet`): the recorded fleet states go to the operator screen at any
speed; nothing is simulated.

Landmark recordings (``.jsonl`` / ``.jsonl.gz``) become a recording of hand observations
(:func:`from_landmarks`), ticked as the demo ticks them, and can be written as MCAP
(:func:`convert`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swarmpaint.app.operator_runs import LEAD_IN_S, SETTLE_S, make_fleet
from swarmpaint.app.recordings.messages import (
    TOPIC_ACTIONS,
    TOPIC_COMMANDS,
    TOPIC_FLEET,
    TOPIC_HANDS,
    TOPIC_MODE,
    TOPIC_PATH,
    HandFrame,
    ModeChange,
    OperatorAction,
    PathMessage,
)
from swarmpaint.app.recordings.reader import SessionRecording
from swarmpaint.app.recordings.writer import SessionWriter
from swarmpaint.app.runtime import Publisher, RunResult, Runtime, ScheduledFrames
from swarmpaint.app.ticks import CommandOutcome, TickListener, TickRecord
from swarmpaint.config import Config
from swarmpaint.errors import FlightError, InputDataError
from swarmpaint.perception.recording import read_recording
from swarmpaint.perception.types import Frame
from swarmpaint.session import Mode, OperatorSession
from swarmpaint.swarm.fleet import FleetState
from swarmpaint.vehicles.clock import Clock, WallClock

NOT_REPLAYED = frozenset({"calibrate", "cancel_calibration"})
"""Operator actions a re-run leaves out (module docstring)."""
EXTRA_S = 120.0
"""Longest a re-run goes on after the recording's end, waiting for the swarm to land [s]."""
LANDMARKS_SOURCE = "landmarks"
"""``meta["source"]`` of a landmark recording replayed or converted: hand observations alone."""
_EPS_S = 1e-9


class RecordedFrames:
    """The recorded frames, each released at the tick that consumed it (a ``FrameFeed``)."""

    def __init__(self, frames: list[HandFrame]) -> None:
        self.frames = frames
        self._next = 0

    def poll(self, t_s: float) -> list[Frame]:
        """Frames consumed by ticks up to ``t_s``, with their recorded timestamps."""
        out: list[Frame] = []
        while self._next < len(self.frames) and self.frames[self._next].tick_s <= t_s + _EPS_S:
            out.append(self.frames[self._next].frame)
            self._next += 1
        return out

    @property
    def exhausted(self) -> bool:
        """True once every frame was released."""
        return self._next >= len(self.frames)


class RecordedActions:
    """The recorded operator actions at their ticks (a ``Publisher``); snapshots go to ``screen``.

    ``now_s`` is the loop's clock (a tick at ``t`` sees the actions recorded up to ``t``).
    """

    def __init__(
        self,
        actions: list[OperatorAction],
        now_s: Callable[[], float],
        screen: Publisher | None = None,
    ) -> None:
        self.pending = [a for a in actions if a.action.get("type") not in NOT_REPLAYED]
        self.left_out = len(actions) - len(self.pending)
        self.now_s = now_s
        self.screen = screen

    def publish(self, snapshot: dict[str, Any]) -> None:
        """Show the snapshot on the operator screen, if there is one."""
        if self.screen is not None:
            self.screen.publish(snapshot)

    def actions(self) -> list[dict[str, Any]]:
        """The recorded actions due by now (the screen's own are not applied: it only watches)."""
        if self.screen is not None:
            self.screen.actions()
        t_s, due = self.now_s(), []
        while self.pending and self.pending[0].tick_s <= t_s + _EPS_S:
            due.append(self.pending.pop(0).action)
        return due


@dataclass
class Trace:
    """What a run did, tick by tick: its command outcomes and its fleet phases (a listener)."""

    outcomes: list[CommandOutcome] = field(default_factory=list)
    phases: list[str] = field(default_factory=list)
    """The fleet phase of each tick."""

    def on_tick(self, tick: TickRecord) -> None:
        """Take one tick's outcomes and phase."""
        self.outcomes.extend(tick.outcomes)
        self.phases.append(str(tick.state.phase))


class ScaledClock:
    """Wall-clock time run ``speed`` times as fast (``speed`` 2: a minute in 30 s)."""

    def __init__(self, speed: float, wall: Clock | None = None) -> None:
        self.speed = speed
        self.wall = wall or WallClock()

    def now_s(self) -> float:
        """Loop time [s]: wall time since the start times ``speed``."""
        return self.wall.now_s() * self.speed

    def wait_until(self, t_s: float) -> None:
        """Wait until loop time ``t_s``."""
        self.wall.wait_until(t_s / self.speed)


def replay_config(recording: SessionRecording, model: str | None = None) -> Config:
    """The recorded configuration flying the simulator in this process (an operator's session on
    the bus too), with ``model`` as classifier if given."""
    cfg = recording.config.replace("vehicle", backend="simulator").replace("bus", operator="")
    return cfg if model is None else cfg.replace("gestures", model=model)


@dataclass
class Rerun:
    """A re-run: the runtime's result, its trace, and the actions it left out."""

    result: RunResult
    trace: Trace
    actions_left_out: int


def rerun(
    recording: SessionRecording,
    cfg: Config,
    clock: Clock,
    screen: Publisher | None = None,
    listeners: tuple[TickListener, ...] = (),
) -> Rerun:
    """Re-run ``recording`` through the pipeline under ``cfg`` on ``clock`` (module docstring).

    It ends at the recording's end when the recording is cut or its last fleet state has drones
    in the air (a run stopped by Ctrl-C or a signal), else once every frame was fed, the swarm is
    down and :data:`~swarmpaint.app.operator_runs.SETTLE_S` has passed (at most
    :data:`EXTRA_S` after the recording's end).
    """
    hands: list[HandFrame] = recording.of(TOPIC_HANDS)
    feed = RecordedFrames(hands)
    publisher = RecordedActions(recording.of(TOPIC_ACTIONS), clock.now_s, screen)
    trace = Trace()
    end_s = recording.end_s
    last_frame_s = hands[-1].tick_s if hands else 0.0
    states: list[FleetState] = recording.of(TOPIC_FLEET)
    # cut off by a crash, or stopped (Ctrl-C, a signal) with the swarm still in the air
    ends_early = recording.truncated or bool(states and np.any(states[-1].airborne))

    def done(rt: Runtime) -> bool:
        if ends_early:
            return rt.t_s + _EPS_S >= end_s
        landed = rt.session is not None and rt.session.mode == Mode.LANDED
        settled = rt.t_s + _EPS_S >= max(end_s, last_frame_s + SETTLE_S)
        return feed.exhausted and landed and settled

    limit_s = end_s + (1.0 / cfg.swarm.control_rate_hz if ends_early else EXTRA_S)
    with make_fleet(cfg) as fleet:
        runtime = Runtime(
            cfg, fleet, feed, clock, publisher=publisher, listeners=(trace, *listeners)
        )
        result = runtime.run(until=done, max_duration_s=limit_s)
    return Rerun(result, trace, publisher.left_out)


def _command_line(c: CommandOutcome) -> str:
    return f"{c.name} ({c.source}) -> {c.mode}"


def _runs(phases: list[str]) -> list[str]:
    """``phases`` with repeats collapsed: the order of the phases the fleet went through."""
    return [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]


@dataclass(frozen=True)
class Comparison:
    """The recorded and the re-run commands and phases, and where they differ."""

    recorded: list[CommandOutcome]
    replayed: list[CommandOutcome]
    recorded_phases: list[str]
    replayed_phases: list[str]
    comparable: bool = True
    """False for a recording of hand observations alone (landmarks): nothing to compare with."""

    @property
    def commands_match(self) -> bool:
        """True when both executed the same commands, from the same sources, into the same modes."""
        return [_command_line(c) for c in self.recorded] == [
            _command_line(c) for c in self.replayed
        ]

    @property
    def phases_match(self) -> bool:
        """True when the fleet went through the same phases in the same order."""
        return self.recorded_phases == self.replayed_phases

    @property
    def max_time_shift_s(self) -> float | None:
        """Largest difference of a matching command's time [s] (None when they do not match)."""
        if not self.commands_match or not self.recorded:
            return None
        return max(abs(a.t_s - b.t_s) for a, b in zip(self.recorded, self.replayed, strict=True))

    def lines(self) -> list[str]:
        """The verdict, then both lists' differences (unified diff, recorded first)."""
        if not self.comparable:
            verdict = "the recording holds hand observations alone, no commands to compare with"
        else:
            verdict = "the same" if self.commands_match else "DIFFERENT"
        out = [f"commands: {len(self.recorded)} recorded, {len(self.replayed)} re-run: {verdict}"]
        if self.recorded_phases:
            out.append(
                f"fleet phases: {' > '.join(self.recorded_phases)}: "
                + ("the same" if self.phases_match else "DIFFERENT")
            )
        out += _diff(
            [f"{c.t_s:8.2f} s  {_command_line(c)}" for c in self.recorded],
            [f"{c.t_s:8.2f} s  {_command_line(c)}" for c in self.replayed],
            "commands",
            self.commands_match,
        )
        out += _diff(self.recorded_phases, self.replayed_phases, "phases", self.phases_match)
        return out

    def as_dict(self) -> dict[str, Any]:
        """For ``report.json``."""
        return {
            # None: nothing recorded to compare with (a landmark or converted recording)
            "commands_match": self.commands_match if self.comparable else None,
            "phases_match": self.phases_match if self.comparable else None,
            "max_time_shift_s": self.max_time_shift_s,
            "recorded_commands": [_command_line(c) for c in self.recorded],
            "replayed_commands": [_command_line(c) for c in self.replayed],
            "recorded_phases": self.recorded_phases,
            "replayed_phases": self.replayed_phases,
        }


def _diff(recorded: list[str], replayed: list[str], what: str, same: bool) -> list[str]:
    if same or not recorded:
        return []
    return list(
        difflib.unified_diff(
            recorded, replayed, f"recorded {what}", f"re-run {what}", n=1, lineterm=""
        )
    )


def compare(recording: SessionRecording, run: Rerun) -> Comparison:
    """The recorded run against its re-run, both up to the recording's end when it was cut."""
    end_s = recording.end_s if recording.truncated else math.inf
    recorded = [c for c in recording.of(TOPIC_COMMANDS) if c.accepted and c.t_s <= end_s]
    replayed = [c for c in run.trace.outcomes if c.accepted and c.t_s <= end_s + _EPS_S]
    states: list[FleetState] = recording.of(TOPIC_FLEET)
    recorded_phases = _runs([str(s.phase) for s in states])
    replayed_phases = _runs(run.trace.phases) if recorded_phases else []
    comparable = recording.meta.get("source") != LANDMARKS_SOURCE
    return Comparison(recorded, replayed, recorded_phases, replayed_phases, comparable)


def from_landmarks(path: str | Path, cfg: Config) -> SessionRecording:
    """A landmark recording as a recording of hand observations, ticked as the demo ticks them.

    The frames are released by :class:`~swarmpaint.app.runtime.ScheduledFrames` (the first one
    :data:`~swarmpaint.app.operator_runs.LEAD_IN_S` after the start) at ticks of
    ``swarm.control_rate_hz``, exactly as ``swarmpaint demo --recording`` consumes them.
    """
    meta, frames = read_recording(path, cfg.recording)
    feed = ScheduledFrames(frames, start_s=LEAD_IN_S)
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    hands: list[HandFrame] = []
    k = 0
    while not feed.exhausted:
        t_s = 0.0 + k * dt_s
        hands += [HandFrame(t_s, f) for f in feed.poll(t_s)]
        k += 1
    p = Path(path)
    return SessionRecording(
        path=p,
        metadata={},
        config=cfg,
        meta={"source": LANDMARKS_SOURCE, "recording": str(p), "recording_meta": meta},
        messages={TOPIC_HANDS: hands},
        counts={TOPIC_HANDS: len(hands)},
        size_bytes=p.stat().st_size,
        bytes_read=p.stat().st_size,
        end_s=hands[-1].tick_s if hands else 0.0,
    )


def convert(source: str | Path, out: str | Path, cfg: Config) -> SessionRecording:
    """Write the landmark recording ``source`` as an MCAP recording ``out``; returns what it holds."""
    recording = from_landmarks(source, cfg)
    if not recording.of(TOPIC_HANDS):
        raise InputDataError(f"{source} holds no hand frames: nothing to convert")
    with SessionWriter(cfg, out, meta=recording.meta) as writer:
        for hand in recording.of(TOPIC_HANDS):
            writer.write(TOPIC_HANDS, hand.tick_s, hand)
    return recording


class RecordedFleet:
    """The recorded fleet state as the session's fleet, for the operator screen's snapshot.

    A played-back fleet flies nothing: every command raises :class:`FlightError`.
    """

    def __init__(self, state: FleetState) -> None:
        self.state = state
        self.is_idle = True

    def _refuse(self, *_args: object, **_kwargs: object) -> None:
        raise FlightError("a played-back fleet takes no command")

    take_off = land = hover = emergency_land = _refuse
    follow_path = go_to_formation = set_formation_pose = _refuse


def play_fleet(
    recording: SessionRecording,
    publisher: Publisher,
    clock: Clock,
    publish_hz: float = 20.0,
) -> int:
    """Play the recorded fleet states to ``publisher`` on ``clock``; returns the states shown.

    Each snapshot holds the recorded fleet, the mode and events of the recorded commands and the
    path being flown; nothing is simulated, so any ``clock`` speed shows the same flight. Each
    state is shown with the commands, mode and path written up to it: those of its own tick (a
    session's fleet state is the fleet after the tick's step, one control period later than the
    tick), never those of the next.
    """
    states: list[FleetState] = recording.of(TOPIC_FLEET)
    if not states:
        return 0
    session = OperatorSession(recording.config, RecordedFleet(states[0]))
    events = _Events(recording, session)
    shown, next_s = 0, -math.inf
    for state, logged_s in zip(states, recording.logged_s[TOPIC_FLEET], strict=True):
        t_s = state.time_s
        events.until(logged_s)
        if t_s + _EPS_S < next_s:
            continue
        next_s = max(next_s + 1.0 / publish_hz, t_s)
        clock.wait_until(t_s)
        session.fleet = RecordedFleet(state)
        snapshot = session.snapshot()
        snapshot["t_s"] = t_s
        publisher.publish(snapshot)
        shown += 1
    return shown


class _Events:
    """The recorded commands, modes and paths, applied to a session up to a loop time."""

    def __init__(self, recording: SessionRecording, session: OperatorSession) -> None:
        self.session = session
        self.commands: list[CommandOutcome] = list(recording.of(TOPIC_COMMANDS))
        self.modes: list[ModeChange] = list(recording.of(TOPIC_MODE))
        self.paths: list[PathMessage] = list(recording.of(TOPIC_PATH))

    def until(self, t_s: float) -> None:
        """Apply everything recorded up to ``t_s``."""
        session = self.session
        while self.commands and self.commands[0].t_s <= t_s + _EPS_S:
            c = self.commands.pop(0)
            text = _command_line(c) if c.accepted else str(c.reason)
            session.events.append(f"{c.t_s:.1f} s {text}")
        while self.modes and self.modes[0].t_s <= t_s + _EPS_S:
            session.mode = Mode(self.modes.pop(0).mode)
        while self.paths and self.paths[0].t_s <= t_s + _EPS_S:
            session.processed_path = self.paths.pop(0).path
