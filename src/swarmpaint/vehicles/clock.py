"""Clocks injected into backends: simulated time (as fast as the CPU allows) or wall-clock time.

Tests and benchmarks use :class:`SimClock`, so nothing ever sleeps; live runs use :class:`WallClock`,
which paces the simulator to real time (the clock is injected, so one session runs unchanged in tests and live).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np
import numpy.typing as npt


class Clock(Protocol):
    """A source of time that a backend waits on."""

    def now_s(self) -> float:
        """Seconds since the clock started."""
        ...

    def wait_until(self, t_s: float) -> None:
        """Return once ``now_s() >= t_s``."""
        ...


class SimClock:
    """Simulated time: ``wait_until`` jumps straight to the asked time."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t_s = start_s

    def now_s(self) -> float:
        """Current simulated time [s]."""
        return self._t_s

    def wait_until(self, t_s: float) -> None:
        """Move time forward to ``t_s`` (never backwards)."""
        self._t_s = max(self._t_s, t_s)


class WallClock:
    """Real time from a monotonic source; ``wait_until`` sleeps, deadlines do not drift."""

    def __init__(
        self,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self._monotonic = monotonic
        self._sleep = sleep
        self._origin_s: float | None = None

    def now_s(self) -> float:
        """Seconds since the first call on this clock."""
        if self._origin_s is None:
            self._origin_s = self._monotonic()
        return self._monotonic() - self._origin_s

    def wait_until(self, t_s: float) -> None:
        """Sleep until ``t_s``; returns at once when that time has passed (the caller is late)."""
        remaining_s = t_s - self.now_s()
        if remaining_s > 0:
            self._sleep(remaining_s)


class TickPacer:
    """Successive control ticks on ``clock``: each :meth:`wait` returns ``dt_s`` after the last
    tick, or at once when that time has passed, without bursting to catch up (a late radio or bus
    loop goes on from now instead of sending several ticks at once)."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._next_s = clock.now_s()

    def restart(self) -> None:
        """The next tick counts from now."""
        self._next_s = self._clock.now_s()

    def wait(self, dt_s: float) -> None:
        """Wait for the next tick, ``dt_s`` after the last one."""
        self._next_s = max(self._next_s + dt_s, self._clock.now_s())
        self._clock.wait_until(self._next_s)


LATE_TICK_PERIODS = 0.5
"""A tick that begins this many periods or more after it was due is late (benchmarks' "on time")."""


def tick_lateness_s(starts_s: npt.ArrayLike, period_s: float) -> npt.NDArray[np.float64]:
    """How late [s] each tick began against :class:`TickPacer`'s schedule: tick k is due one
    period after tick k-1 began (the pacer does not catch up, so one stall makes only the ticks it
    delayed late, not every tick after it); the first tick is never late."""
    starts = np.asarray(starts_s, dtype=np.float64)
    late = np.zeros(starts.shape)
    late[1:] = np.diff(starts) - period_s
    return late
