"""A test rig for the operator session: the real fleet over the simulator, a fake clock, and
scripted gesture streams (stable gestures with their hold times, and hand poses)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pytest
from session_poses import hand

from swarmpaint.config import Config
from swarmpaint.gestures.pose import HandPose
from swarmpaint.gestures.types import GESTURES, Gesture, GestureEstimate
from swarmpaint.session import Command, OperatorSession
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.vehicles.simulator import QuadrotorSimulator


@dataclass(frozen=True)
class Stable:
    """A stabilized gesture as the session reads it."""

    gesture: Gesture
    confidence: float
    held_s: float
    hand_present: bool


PoseFn = Callable[[float], HandPose]


class Rig:
    """Ticks session and fleet together at the control rate with a simulated clock."""

    def __init__(self, cfg: Config, n_drones: int) -> None:
        self.cfg = cfg
        self.sim = QuadrotorSimulator(n_drones, cfg.vehicle, cfg.zone)
        self.fleet = Fleet(self.sim, cfg)
        self.fleet.open()
        self.session = OperatorSession(cfg, self.fleet)
        self.dt_s = 1.0 / cfg.swarm.control_rate_hz
        self.t_s = 0.0
        self.commands: list[Command] = []
        self.states: list[object] = []
        self._gesture: Gesture | None = None
        self._since_s = 0.0

    def tick(
        self, gesture: Gesture | None, pose: HandPose | None, raw: Gesture | None = None
    ) -> list[Command]:
        """One frame; ``raw`` is the unsmoothed classification (None: the same as ``gesture``)."""
        if gesture != self._gesture:
            self._gesture, self._since_s = gesture, self.t_s
        present = gesture is not None
        stable = Stable(gesture or Gesture.NONE, 0.95, self.t_s - self._since_s, present)
        estimate = None
        if raw is not None:
            estimate = GestureEstimate(raw, 0.95, np.zeros(len(GESTURES)))
        fired = self.session.update(stable, pose if present else None, self.t_s, estimate)
        self.commands += fired
        self.states.append(self.fleet.step(self.dt_s))
        self.t_s += self.dt_s
        return fired

    def run(
        self,
        seconds: float,
        gesture: Gesture | None = Gesture.NONE,
        pose: PoseFn | None = None,
        raw: Gesture | None = None,
    ) -> list[Command]:
        """Show ``gesture`` (None: no hand) for ``seconds``; returns the commands fired."""
        fired: list[Command] = []
        start = self.t_s
        for _ in range(round(seconds / self.dt_s)):
            p = pose(self.t_s - start) if pose else hand()
            fired += self.tick(gesture, p, raw)
        return fired

    def until(
        self,
        done: Callable[[], bool],
        timeout_s: float = 30.0,
        gesture: Gesture | None = Gesture.NONE,
    ) -> float:
        """Run until ``done()``; returns the time it took; fails after ``timeout_s``."""
        start = self.t_s
        while not done():
            assert self.t_s - start < timeout_s, f"not done after {timeout_s} s"
            self.tick(gesture, hand())
        return self.t_s - start

    def names(self) -> list[str]:
        return [c.name for c in self.commands]

    def positions(self) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        for s in self.states:
            yield s.positions_m, s.airborne  # type: ignore[attr-defined]

    def take_off(self) -> None:
        """Thumbs up until the session hovers."""
        from swarmpaint.session import Mode

        self.run(1.2, Gesture.THUMBS_UP)
        self.until(lambda: self.session.mode == Mode.HOVER)
        self.run(0.2, Gesture.NONE)


@pytest.fixture
def rig() -> Callable[..., Rig]:
    """``rig(cfg=None, n_drones=3)`` makes a fresh rig."""

    def make(cfg: Config | None = None, n_drones: int = 3) -> Rig:
        return Rig(cfg or Config(), n_drones)

    return make
