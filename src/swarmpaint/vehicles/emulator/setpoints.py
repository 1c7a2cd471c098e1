"""Decoding of the setpoint packets cflib 0.1.34 encodes (``commander.py``, ``high_level_commander.py``).

Generic commander (port 7, channel 0), first byte the type: stop (0), velocity in the world frame
(8; legacy 1), hover (10; legacy 5: body-frame vx, vy, yaw rate, absolute height; the emulated drone
keeps yaw 0, so body and world frames agree), full state (6: int16 millimetres, mm/s, mm/s^2, a
compressed quaternion and int16 milli-degrees/s), position (7: float metres and degrees). The
emulator flies position and velocity; acceleration, attitude and rates are decoded and not used.
High-level commander (port 8): group mask (0), take-off (1; 7 with yaw), land (2; 8 with yaw),
stop (3), go-to (4; 12 with the linear flag).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Final

import numpy as np

from swarmpaint.vehicles.backend import FloatArray
from swarmpaint.vehicles.emulator.commander import finite


class StopSetpoint:
    """The stop setpoint: motors off at once."""


STOP: Final = StopSetpoint()

LowLevel = tuple[FloatArray | None, FloatArray, tuple[bool, bool, bool]]
"""(position or None to hold the current target, velocity, axes whose position follows velocity)."""

_FOLLOW_ALL = (True, True, True)
_FOLLOW_XY = (True, True, False)
_FOLLOW_NONE = (False, False, False)


def decode_generic_setpoint(payload: bytes) -> LowLevel | StopSetpoint | None:
    """A generic-commander setpoint; None for a type the emulator does not fly or a bad number."""
    kind = payload[0]
    if kind == 0:
        return STOP
    if kind == 6:
        values = struct.unpack_from("<9h", payload, 1)
        position = np.array(values[0:3], dtype=np.float64) / 1000.0
        velocity = np.array(values[3:6], dtype=np.float64) / 1000.0
        return position, velocity, _FOLLOW_NONE
    if kind not in (1, 5, 7, 8, 10):
        return None
    a, b, c, d = struct.unpack_from("<4f", payload, 1)
    if not finite(a, b, c, d):
        return None
    if kind == 7:
        return np.array([a, b, c]), np.zeros(3), _FOLLOW_NONE
    if kind in (1, 8):
        return None, np.array([a, b, c]), _FOLLOW_ALL
    return np.array([0.0, 0.0, d]), np.array([a, b, 0.0]), _FOLLOW_XY


@dataclass(frozen=True)
class HighLevelCommand:
    """A decoded high-level command. ``values``: the new mask, or (x, y, z [m], duration [s])."""

    kind: str
    """"group", "stop", "takeoff", "land" or "goto"."""
    group_mask: int
    values: tuple[float, ...] = ()
    relative: bool = False
    linear: bool = False


def decode_high_level(payload: bytes) -> HighLevelCommand | None:
    """A high-level command; None for one the emulator does not fly (trajectories, spirals)."""
    command = payload[0]
    if command == 0:
        return HighLevelCommand("group", 0, (float(payload[1]),))
    if command == 3:
        return HighLevelCommand("stop", payload[1])
    if command in (1, 2):
        group, height_m, duration_s = struct.unpack_from("<Bff", payload, 1)
        kind = "takeoff" if command == 1 else "land"
        return HighLevelCommand(kind, group, (0.0, 0.0, height_m, duration_s))
    if command in (7, 8):
        group, height_m, _yaw, _use_current_yaw, duration_s = struct.unpack_from(
            "<Bff?f", payload, 1
        )
        kind = "takeoff" if command == 7 else "land"
        return HighLevelCommand(kind, group, (0.0, 0.0, height_m, duration_s))
    if command == 4:
        group, relative, x, y, z, _yaw, duration_s = struct.unpack_from("<BBfffff", payload, 1)
        return HighLevelCommand("goto", group, (x, y, z, duration_s), relative=bool(relative))
    if command == 12:
        group, relative, linear, x, y, z, _yaw, duration_s = struct.unpack_from(
            "<BBBfffff", payload, 1
        )
        return HighLevelCommand(
            "goto", group, (x, y, z, duration_s), relative=bool(relative), linear=bool(linear)
        )
    return None
