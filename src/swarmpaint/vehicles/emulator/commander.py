"""The emulated Crazyflie's commander: which setpoint flies the drone now, and what it asks for.

It follows the firmware's commander, high-level commander and supervisor watchdog:

- a streamed (low-level) setpoint takes control at once and stops any high-level trajectory;
- ``send_notify_setpoint_stop(ms)`` hands control to the high-level commander after ``ms``; with
  no trajectory there, the firmware's high-level commander outputs its null setpoint: motors off,
  so a client sends its high-level command right after the notification (as cflib's examples do);
- a high-level command sent while setpoints stream waits until the stream is 0.5 s old;
- with no new low-level setpoint for 0.5 s the drone lands by itself: it holds x and y and descends
  at 0.3 m/s, motors off once on the floor. (The firmware levels out after 0.5 s and cuts the
  motors after 2 s; the emulator lands instead, so that a lost link does not drop a drone.)
- high-level take-off, land and go-to fly smooth position-in-time curves (7th-order smoothstep,
  zero velocity, acceleration and jerk at both ends, the shape of the firmware's planner at rest) or
  straight lines at constant speed (``linear``); a landing ends with the motors off.

Everything here is per drone and plain Python: it runs once per physics tick per drone to produce
the simulator's setpoint row; the physics itself stays vectorized.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from swarmpaint.vehicles.backend import FloatArray

SETPOINT_TIMEOUT_S = 0.5
"""No low-level setpoint for this long: the watchdog takes over (the firmware's value)."""
TIMEOUT_DESCENT_MPS = 0.3
"""Descent speed of the watchdog's landing."""
_BELOW_FLOOR_M = 0.1
"""A landing's target ends this far under the floor, so that the drone touches down."""
_TOUCHDOWN_S = 0.1
"""A watchdog landing cuts the motors only after this long on the floor."""


class Mode(enum.Enum):
    """What controls the drone; the values are the names :meth:`CrazyflieEmulator.stats` reports."""

    IDLE = "idle"
    LOW_LEVEL = "low-level"
    HIGH_LEVEL = "high-level"
    TIMEOUT_LANDING = "timeout-landing"
    STOPPED = "stopped"


def smoothstep7(tau: float) -> tuple[float, float]:
    """Progress ``s`` and its rate ``ds/dtau`` of the 7th-order rest-to-rest curve, ``tau`` in [0, 1]."""
    t = min(1.0, max(0.0, tau))
    s = t**4 * (35.0 - 84.0 * t + 70.0 * t**2 - 20.0 * t**3)
    ds = 140.0 * t**3 * (1.0 - t) ** 3
    return s, ds


@dataclass(frozen=True)
class Trajectory:
    """A high-level segment from ``start_m`` to ``end_m`` in ``duration_s`` from ``t0_s``."""

    t0_s: float
    duration_s: float
    start_m: FloatArray
    end_m: FloatArray
    linear: bool = False
    lands: bool = False
    """A landing: the motors stop at its end."""

    def evaluate(self, now_s: float) -> tuple[FloatArray, FloatArray]:
        """Position [m] and velocity [m/s] at ``now_s`` (the end point after the end)."""
        tau = (now_s - self.t0_s) / self.duration_s
        if tau >= 1.0:
            return self.end_m.copy(), np.zeros(3)
        if self.linear:
            s, ds = max(0.0, tau), (1.0 if tau >= 0.0 else 0.0)
        else:
            s, ds = smoothstep7(tau)
        delta = self.end_m - self.start_m
        return self.start_m + s * delta, (ds / self.duration_s) * delta

    def finished(self, now_s: float) -> bool:
        """True once the segment's time is over."""
        return now_s >= self.t0_s + self.duration_s


@dataclass(frozen=True)
class LowLevelSetpoint:
    """A streamed setpoint. ``integrate`` marks the axes whose position follows the velocity."""

    t_s: float
    position_m: FloatArray
    velocity_mps: FloatArray
    integrate: tuple[bool, bool, bool] = (False, False, False)

    def evaluate(self, now_s: float) -> tuple[FloatArray, FloatArray]:
        """Target position and velocity at ``now_s``."""
        p = self.position_m.copy()
        dt_s = now_s - self.t_s
        for axis, follows in enumerate(self.integrate):
            if follows:
                p[axis] += self.velocity_mps[axis] * dt_s
        return p, self.velocity_mps.copy()


class Commander:
    """One drone's setpoint arbitration; ``row`` gives the simulator's target for this instant."""

    def __init__(self) -> None:
        self.mode = Mode.IDLE
        self._low: LowLevelSetpoint | None = None
        self._trajectory: Trajectory | None = None
        self._handover_at_s: float | None = None
        self._landing_from: tuple[float, FloatArray] | None = None
        self._on_floor_since_s: float | None = None
        self._last_target: tuple[FloatArray, FloatArray] | None = None

    @property
    def target_m(self) -> FloatArray | None:
        """The position the controller flies to now [m] (the firmware's ``ctrltarget``); None
        with the motors off."""
        return None if self._last_target is None else self._last_target[0]

    @property
    def trajectory(self) -> Trajectory | None:
        """The high-level segment being flown (or waiting for control); None when stopped."""
        return self._trajectory

    def low_level(
        self,
        now_s: float,
        position_m: FloatArray | None,
        velocity_mps: FloatArray,
        integrate: tuple[bool, bool, bool],
        state_position_m: FloatArray,
    ) -> None:
        """A streamed setpoint. ``position_m`` None: hold where the last target (or the drone) is."""
        if position_m is None or any(integrate):
            base = self._current_target_position(now_s, state_position_m)
            position_m = base if position_m is None else np.where(integrate, base, position_m)
        self._low = LowLevelSetpoint(now_s, position_m, velocity_mps, integrate)
        self._trajectory = None
        self._handover_at_s = None
        self._landing_from = None
        self.mode = Mode.LOW_LEVEL

    def stop(self) -> None:
        """Motors off at once (stop setpoint, high-level stop, emergency stop, disarm)."""
        self.mode = Mode.STOPPED
        self._low = None
        self._trajectory = None
        self._handover_at_s = None
        self._landing_from = None

    def notify_setpoint_stop(self, now_s: float, remain_valid_s: float) -> None:
        """Streamed setpoints end: control passes to the high-level commander after ``remain_valid_s``."""
        if self.mode is Mode.LOW_LEVEL:
            self._handover_at_s = now_s + max(0.0, remain_valid_s)

    def high_level(
        self,
        now_s: float,
        end_m: FloatArray,
        duration_s: float,
        state_position_m: FloatArray,
        *,
        relative: bool = False,
        linear: bool = False,
        vertical: bool = False,
        lands: bool = False,
    ) -> None:
        """Start a high-level segment from the current high-level target (or the drone's position).

        ``relative``: ``end_m`` is an offset; ``vertical`` (take-off, land): only its height counts,
        x and y stay where the segment starts.
        """
        if self.mode is Mode.HIGH_LEVEL and self._trajectory is not None:
            start = self._trajectory.evaluate(now_s)[0]
        else:
            start = state_position_m.copy()
        if vertical:
            end = start.copy()
            end[2] = end_m[2]
        else:
            end = start + end_m if relative else end_m.copy()
        self._trajectory = Trajectory(now_s, duration_s, start, end, linear=linear, lands=lands)
        if self.mode is not Mode.LOW_LEVEL:
            self.mode = Mode.HIGH_LEVEL
            self._landing_from = None

    def row(
        self, now_s: float, state_position_m: FloatArray, airborne: bool
    ) -> tuple[FloatArray, FloatArray, bool]:
        """Target position [m], velocity [m/s] and whether the motors should run, at ``now_s``."""
        self._update_mode(now_s, state_position_m)
        target = self._target(now_s, state_position_m, airborne)
        if target is None:
            self._last_target = None
            return state_position_m.copy(), np.zeros(3), False
        self._last_target = target
        return target[0], target[1], True

    def _update_mode(self, now_s: float, state_position_m: FloatArray) -> None:
        if self.mode is not Mode.LOW_LEVEL or self._low is None:
            return
        if self._handover_at_s is not None and now_s >= self._handover_at_s:
            self._hand_over_to_high_level()
        elif now_s - self._low.t_s > SETPOINT_TIMEOUT_S:
            if self._trajectory is not None:
                self._hand_over_to_high_level()
            else:
                self.mode = Mode.TIMEOUT_LANDING
                self._landing_from = (now_s, state_position_m.copy())
                self._on_floor_since_s = None
                self._low = None

    def _hand_over_to_high_level(self) -> None:
        self._low = None
        self._handover_at_s = None
        self.mode = Mode.HIGH_LEVEL if self._trajectory is not None else Mode.STOPPED

    def _target(
        self, now_s: float, state_position_m: FloatArray, airborne: bool
    ) -> tuple[FloatArray, FloatArray] | None:
        if self.mode is Mode.LOW_LEVEL and self._low is not None:
            return self._low.evaluate(now_s)
        if self.mode is Mode.HIGH_LEVEL and self._trajectory is not None:
            if self._trajectory.lands and self._trajectory.finished(now_s):
                self.stop()
                return None
            return self._trajectory.evaluate(now_s)
        if self.mode is Mode.TIMEOUT_LANDING and self._landing_from is not None:
            return self._timeout_landing(now_s, airborne)
        return None

    def _timeout_landing(
        self, now_s: float, airborne: bool
    ) -> tuple[FloatArray, FloatArray] | None:
        assert self._landing_from is not None
        t0_s, start = self._landing_from
        if not airborne:
            if self._on_floor_since_s is None:
                self._on_floor_since_s = now_s
            if now_s - self._on_floor_since_s >= _TOUCHDOWN_S:
                self.stop()
                return None
        else:
            self._on_floor_since_s = None
        target = start.copy()
        target[2] = max(start[2] - TIMEOUT_DESCENT_MPS * (now_s - t0_s), -_BELOW_FLOOR_M)
        velocity = np.array(
            [0.0, 0.0, -TIMEOUT_DESCENT_MPS if target[2] > -_BELOW_FLOOR_M else 0.0]
        )
        return target, velocity

    def _current_target_position(self, now_s: float, state_position_m: FloatArray) -> FloatArray:
        if self.mode is Mode.LOW_LEVEL and self._low is not None:
            return self._low.evaluate(now_s)[0]
        if self._last_target is not None:
            return self._last_target[0].copy()
        return state_position_m.copy()


def finite(*values: float) -> bool:
    """True when every value is a finite number (a setpoint with NaN is refused)."""
    return all(math.isfinite(v) for v in values)
