"""False and missed commands end to end: hand streams through the stabilizer and the hold rules.

A per-frame accuracy says little about what the operator lives with: a command fires only when a
gesture has been the *stable* gesture (:class:`~swarmpaint.gestures.stabilizer.GestureStabilizer`)
for the hold time of its binding (:class:`~swarmpaint.session.modes.GestureMap`). This module
replays streams of per-frame class probabilities through exactly that stabilizer and, for every
mode at once, the session's hold rule (a binding fires once its gesture has been stable for its
hold time, once per hold), and counts:

- **false commands**: stable holds of a command gesture long enough to fire in *any* mode, in
  streams in which the operator meant no command (the worst case over modes);
- **missed commands**: streams of one held gesture in which it never became stable for the
  longest hold any mode asks of it.

Streams are made of real rows (:func:`none_stream`, :func:`held_stream`): real ``none`` hands in
the order their source recorded them, joined by transitions that pass through real hands of
other classes (the shape a hand takes for a moment while it changes), and real bursts of one
held gesture with the source's own jitter.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.gestures.stabilizer import GestureStabilizer
from swarmpaint.gestures.types import GESTURES, Gesture, GestureEstimate
from swarmpaint.session.modes import GestureMap, Mode

FloatArray = npt.NDArray[np.float64]
Classify = Callable[[FloatArray], FloatArray]
"""Landmarks (m, 21, 2) -> probabilities (m, 9) in :data:`GESTURES` order."""
Source = tuple[Classify, FloatArray, npt.NDArray[np.str_]]
"""One source's classifier, its landmarks (m, 21, 2) and labels (m,) in recording order."""

FRAME_RATE_HZ = 30.0
TRANSITION_S = (0.15, 0.4)
"""Duration of a transition between two bursts (half of it towards the passing shape)."""
BURST_S = (1.0, 4.0)
"""Duration of one real burst of ``none`` rows in a stream."""


@dataclass(frozen=True)
class Hold:
    """A stable gesture and how long it stayed stable [s]."""

    gesture: Gesture
    duration_s: float


def stable_holds(probabilities: FloatArray, cfg: Config, rate_hz: float) -> list[Hold]:
    """The stable gestures of a stream of probabilities (frames, 9) at ``rate_hz``."""
    stabilizer = GestureStabilizer(cfg.gestures)
    holds: list[Hold] = []
    current, start_s = Gesture.NONE, 0.0
    t_s = 0.0
    for k, p in enumerate(probabilities):
        t_s = k / rate_hz
        estimate = GestureEstimate(GESTURES[int(np.argmax(p))], float(np.max(p)), p)
        gesture = stabilizer.update(estimate, t_s).gesture
        if gesture is not current:
            holds.append(Hold(current, t_s - start_s))
            current, start_s = gesture, t_s
    holds.append(Hold(current, t_s + 1.0 / rate_hz - start_s))
    return [h for h in holds if h.duration_s > 0]


def hold_times_s(cfg: Config) -> dict[Gesture, tuple[float, float]]:
    """(shortest, longest) hold any mode asks of each command gesture that some mode binds."""
    gmap = GestureMap(cfg)
    times: dict[Gesture, list[float]] = {}
    for mode in Mode:
        for gesture, binding in gmap.bindings[mode].items():
            times.setdefault(gesture, []).append(binding.hold_s)
    return {g: (min(t), max(t)) for g, t in times.items()}


def false_commands(holds: list[Hold], cfg: Config, meant: Gesture = Gesture.NONE) -> int:
    """Stable holds of a command gesture other than ``meant`` long enough to fire in a mode."""
    times = hold_times_s(cfg)
    return sum(
        1
        for h in holds
        if h.gesture is not meant and h.gesture in times and h.duration_s >= times[h.gesture][0]
    )


def fired(holds: list[Hold], cfg: Config, meant: Gesture) -> bool:
    """Whether ``meant`` was stable for the longest hold any mode asks of it."""
    need_s = hold_times_s(cfg)[meant][1]
    return any(h.gesture is meant and h.duration_s >= need_s for h in holds)


def _ping_pong(n_rows: int, length: int, start: int) -> npt.NDArray[np.intp]:
    """``length`` row indices walking forward and back over ``n_rows`` rows from ``start``."""
    period = max(2 * n_rows - 2, 1)
    k = (start + np.arange(length)) % period
    return np.where(k < n_rows, k, period - k)


def held_stream(
    rows: FloatArray, rng: np.random.Generator, duration_s: float, rate_hz: float = FRAME_RATE_HZ
) -> FloatArray:
    """``duration_s`` of one held gesture from a source's rows (in recording order)."""
    length = round(duration_s * rate_hz)
    return rows[_ping_pong(len(rows), length, int(rng.integers(len(rows))))]


def _transition(a: FloatArray, via: FloatArray, b: FloatArray, frames: int) -> FloatArray:
    """Landmarks moving from hand ``a`` through the shape ``via`` to hand ``b``."""
    half = max(frames // 2, 1)
    w1 = np.linspace(0.0, 1.0, half + 1)[1:, None, None]
    w2 = np.linspace(0.0, 1.0, frames - half + 2)[1:-1, None, None]
    return np.concatenate([(1 - w1) * a + w1 * via, (1 - w2) * via + w2 * b])


def none_stream(
    none_rows: FloatArray,
    passing_rows: FloatArray,
    rng: np.random.Generator,
    duration_s: float,
    rate_hz: float = FRAME_RATE_HZ,
) -> FloatArray:
    """About ``duration_s`` of real ``none`` bursts joined by transitions through real hands of
    ``passing_rows`` (landmarks (m, 21, 2), all wrist-relative in one scale)."""
    parts: list[FloatArray] = []
    while sum(len(p) for p in parts) < duration_s * rate_hz:
        burst = held_stream(none_rows, rng, float(rng.uniform(*BURST_S)), rate_hz)
        if parts:
            via = passing_rows[int(rng.integers(len(passing_rows)))]
            frames = round(float(rng.uniform(*TRANSITION_S)) * rate_hz)
            parts.append(_transition(parts[-1][-1], via, burst[0], frames))
        parts.append(burst)
    return np.concatenate(parts)


@dataclass(frozen=True)
class StreamFigures:
    """False commands in streams without a meant command, missed commands in held ones."""

    none_minutes: float
    false_by_source: tuple[int, ...]
    """False commands of each source's ``none`` stream, in the order of the sources."""
    held_streams: int
    missed: int
    wrong_in_held: int
    """Commands of another gesture fired during a held stream."""

    @property
    def false_commands(self) -> int:
        """False commands in all ``none`` streams."""
        return sum(self.false_by_source)

    @property
    def false_per_minute(self) -> float:
        """False commands per minute of ``none`` streams."""
        return self.false_commands / max(self.none_minutes, 1e-9)


def stream_figures(
    sources: Sequence[Source],
    cfg: Config,
    seed: int = 0,
    none_s: float = 120.0,
    held_per_class: int = 5,
    rate_hz: float = FRAME_RATE_HZ,
) -> StreamFigures:
    """Streams from each source's rows (landmarks (m, 21, 2), labels (m,)), classified by that
    source's ``classify``: ``none_s`` of ``none`` per source that has ``none`` rows, and
    ``held_per_class`` held streams (the longest hold plus 1 s) of every command it shows."""
    rng = np.random.default_rng(seed)
    times = hold_times_s(cfg)
    minutes, held, missed, wrong = 0.0, 0, 0, 0
    false: list[int] = []
    for classify, hands, labels in sources:
        none = hands[labels == Gesture.NONE.value]
        false.append(0)
        if len(none):
            others = hands[labels != Gesture.NONE.value]
            stream = none_stream(none, others if len(others) else none, rng, none_s, rate_hz)
            false[-1] = false_commands(stable_holds(classify(stream), cfg, rate_hz), cfg)
            minutes += len(stream) / rate_hz / 60.0
        for name in sorted(set(labels.tolist()) - {Gesture.NONE.value}):
            meant = Gesture(name)
            if meant not in times:
                continue
            for _ in range(held_per_class):
                stream = held_stream(hands[labels == name], rng, times[meant][1] + 1.0, rate_hz)
                holds = stable_holds(classify(stream), cfg, rate_hz)
                held += 1
                missed += not fired(holds, cfg, meant)
                wrong += false_commands(holds, cfg, meant)
    return StreamFigures(minutes, tuple(false), held, missed, wrong)


def switch_delay_s(cfg: Config, rate_hz: float = FRAME_RATE_HZ) -> float:
    """How long after a clean switch from ``none`` to a certain gesture it becomes stable [s]:
    what the stabilizer adds to every command's hold time."""
    p = np.zeros((round(3.0 * rate_hz), len(GESTURES)))
    switch = round(1.0 * rate_hz)
    p[:switch, GESTURES.index(Gesture.NONE)] = 1.0
    p[switch:, GESTURES.index(Gesture.ONE)] = 1.0
    holds = stable_holds(p, cfg, rate_hz)
    if holds[-1].gesture is not Gesture.ONE:
        return float("inf")
    return float(sum(h.duration_s for h in holds[:-1]) - switch / rate_hz)
