"""One emulated Crazyflie's firmware: it answers CRTP packets as the real firmware does.

What cflib 0.1.34 sends and waits for (its ``crazyflie/*.py``), answered as the firmware's modules
answer (``crtpservice.c``, ``platformservice.c``, ``crtp_supervisor.c``, ``log.c``,
``param_logic.c``, ``crtp_commander_generic.c``, ``crtp_commander_high_level.c``,
``crtp_localization_service.c``): link echo and source, protocol and firmware version, zero memories,
the log and parameter tables, log blocks, parameter read and write, streamed and high-level
setpoints, external position and pose, arming and emergency stop. The state estimate is the
simulator's truth; external positions are counted and kept, not fused. The Kalman variances start
high after ``kalman.resetEstimation`` and decay below 1e-3 m^2 within a second.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmpaint.vehicles.backend import FloatArray
from swarmpaint.vehicles.emulator.commander import Commander, Mode, finite
from swarmpaint.vehicles.emulator.crtp import (
    LOC_EMERGENCY_STOP,
    LOC_EMERGENCY_STOP_WATCHDOG,
    LOC_EXT_POSE,
    NULL_CHANNEL,
    PORT_COMMANDER,
    PORT_GENERIC,
    PORT_HIGH_LEVEL,
    PORT_LINK,
    PORT_LOCALIZATION,
    PORT_LOG,
    PORT_MEM,
    PORT_PARAM,
    PORT_PLATFORM,
    PORT_SUPERVISOR,
    Reply,
)
from swarmpaint.vehicles.emulator.logblocks import LogBlocks
from swarmpaint.vehicles.emulator.params import Parameters
from swarmpaint.vehicles.emulator.setpoints import (
    HighLevelCommand,
    StopSetpoint,
    decode_generic_setpoint,
    decode_high_level,
)
from swarmpaint.vehicles.emulator.toc import LOG_TOC, toc_reply

log = logging.getLogger(__name__)

PROTOCOL_VERSION = 12
"""CRTP protocol version reported: 12 is the first with the supervisor port cflib 0.1.34 uses."""
FIRMWARE_VERSION = "2025.02"
DEVICE_TYPE_NAME = "Crazyflie 2.1 (emulated)"
DEFAULT_BATTERY_V = 4.15
LOW_POWER_MARGIN_V = 0.1
"""``pm.state`` reports low power below ``pm.lowVoltage`` plus this margin."""
EMPTY_BATTERY_V = 3.0
FULL_BATTERY_V = 4.2
RSSI_DBM = 35
"""``radio.rssi``: minus the received signal strength [dBm] (35: a good link)."""
VARIANCE_AFTER_RESET_M2 = 1.0
VARIANCE_CONVERGED_M2 = 1e-5
VARIANCE_DECAY_S = 0.12
"""Time constant of the position variance after a reset: below 1e-3 m^2 after 1 s."""
EMERGENCY_WATCHDOG_S = 1.0

SUPERVISOR_BITS = {
    "can_be_armed": 0,
    "is_armed": 1,
    "is_auto_armed": 2,
    "can_fly": 3,
    "is_flying": 4,
    "is_tumbled": 5,
    "is_locked": 6,
    "is_crashed": 7,
    "hl_control_active": 8,
    "hl_traj_finished": 9,
    "hl_control_disabled": 10,
}
"""``supervisor.info`` bits, as the firmware's supervisor (and cflib's ``Supervisor``) numbers them."""


@dataclass(frozen=True)
class DroneStats:
    """Counters and state of one emulated drone (what a test checks the link against)."""

    packets_in: int
    """Datagrams received and processed (dropped ones not counted)."""
    packets_out: int
    """Datagrams sent (dropped ones not counted)."""
    dropped_in: int
    dropped_out: int
    setpoints: int
    """Streamed setpoints received (generic commander and legacy commander)."""
    high_level_commands: int
    extpos: int
    """External positions and poses received."""
    last_extpos_m: tuple[float, float, float] | None
    last_extpose_quat: tuple[float, float, float, float] | None
    """Quaternion (qx, qy, qz, qw) of the last external pose; None if only positions came."""
    armed: bool
    motors_on: bool
    locked: bool
    """Emergency-stopped: it refuses to arm until the emulator restarts (as the firmware)."""
    mode: str
    """One of "idle", "low-level", "high-level", "timeout-landing", "stopped"."""
    battery_v: float
    link_up: bool
    """False once a drop_link fault silenced the link."""


@dataclass
class _Counters:
    """The counting fields of :class:`DroneStats`, as the firmware updates them."""

    packets_in: int = 0
    packets_out: int = 0
    dropped_in: int = 0
    dropped_out: int = 0
    setpoints: int = 0
    high_level_commands: int = 0
    extpos: int = 0


_SV_GET_STATE_BITFIELD = 0x0C
_SV_ARM = 0x01
_SV_RECOVER = 0x02
_SV_EMERGENCY_STOP = 0x03
_SV_EMERGENCY_STOP_WATCHDOG = 0x04
_SV_RESPONSE = 0x80

_PLATFORM_REQUEST_ARMING = 1


class DroneFirmware:
    """The firmware of drone ``index``: call :meth:`handle` per packet, :meth:`tick` per physics step.

    Not thread-safe: the emulator calls it under one lock.
    """

    def __init__(
        self, index: int, start_position_m: FloatArray, battery_v: float, drain_v_per_s: float
    ) -> None:
        self.index = index
        self.commander = Commander()
        self.counters = _Counters()
        self.link_up = True
        self.motors_started_s: float | None = None
        """When the motors first ran [s, emulator time]; None before."""
        self._log_blocks = LogBlocks(LOG_TOC)
        self._params = Parameters()
        self._position_m = np.asarray(start_position_m, dtype=np.float64).copy()
        self._velocity_mps = np.zeros(3)
        self._attitude_rad = np.zeros(2)
        self._airborne = False
        self._now_s = 0.0
        self._battery_v = battery_v
        self._drain_v_per_s = drain_v_per_s
        self._reset_s = 0.0
        self._armed = False
        self._locked = False
        self._motors_on = False
        self._watchdog_deadline_s = math.inf
        self._group_mask = 0
        self._last_extpos: tuple[float, float, float] | None = None
        self._last_quat: tuple[float, float, float, float] | None = None
        self._log_values = self._log_getters()
        self._handlers: dict[int, Callable[[int, bytes, float], list[Reply]]] = {
            PORT_LINK: self._link,
            PORT_PLATFORM: self._platform,
            PORT_MEM: self._memory,
            PORT_LOG: self._log,
            PORT_PARAM: self._param,
            PORT_GENERIC: self._generic_commander,
            PORT_COMMANDER: self._legacy_commander,
            PORT_HIGH_LEVEL: self._high_level,
            PORT_LOCALIZATION: self._localization,
            PORT_SUPERVISOR: self._supervisor,
        }

    def handle(self, port: int, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        """Process one packet; the packets the firmware sends back."""
        handler = self._handlers.get(port)
        if handler is None:
            return []
        try:
            return handler(channel, payload, now_s)
        except (struct.error, IndexError, ValueError):
            log.debug("drone %d: malformed packet on port %d channel %d", self.index, port, channel)
            return []

    def tick(
        self,
        now_s: float,
        dt_s: float,
        position_m: FloatArray,
        velocity_mps: FloatArray,
        attitude_rad: FloatArray,
        airborne: bool,
    ) -> tuple[FloatArray, FloatArray, bool]:
        """Take the measured state at ``now_s``; the simulator's (position, velocity, active) row."""
        self._now_s = now_s
        self._position_m, self._velocity_mps = position_m, velocity_mps
        self._attitude_rad, self._airborne = attitude_rad, airborne
        if now_s > self._watchdog_deadline_s:
            self._emergency_stop()
        if self._motors_on:
            self._battery_v = max(EMPTY_BATTERY_V, self._battery_v - self._drain_v_per_s * dt_s)
        target_p, target_v, wants_motors = self.commander.row(now_s, position_m, airborne)
        if not (np.all(np.isfinite(target_p)) and np.all(np.isfinite(target_v))):
            log.warning("drone %d: non-finite target: motors stopped", self.index)
            self.commander.stop()
            wants_motors = False
        active = (
            wants_motors
            and self._armed
            and not self._locked
            and self._params.value("stabilizer.stop") == 0
        )
        self._motors_on = active
        if active and self.motors_started_s is None:
            self.motors_started_s = now_s
        if not active:
            target_p, target_v = position_m.copy(), np.zeros(3)
        return target_p, target_v, active

    def log_packets(self, now_s: float) -> list[bytes]:
        """Payloads of the log blocks due at ``now_s`` (port 5, channel 2)."""
        return self._log_blocks.due(now_s, lambda ident: self._log_values[ident]())

    def next_log_due_s(self) -> float:
        """When the next log block is due [s]; infinity when none runs."""
        return self._log_blocks.next_due_s()

    def stats(self) -> DroneStats:
        """A snapshot of the counters and state."""
        return DroneStats(
            **dataclasses.asdict(self.counters),
            last_extpos_m=self._last_extpos,
            last_extpose_quat=self._last_quat,
            armed=self._armed,
            motors_on=self._motors_on,
            locked=self._locked,
            mode=self.commander.mode.value,
            battery_v=self._battery_v,
            link_up=self.link_up,
        )

    def _link(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        if channel == 0:
            return [(PORT_LINK, 0, payload)]
        if channel == 1:
            return [(PORT_LINK, 1, b"Bitcraze Crazyflie".ljust(30, b"\0"))]
        if channel == NULL_CHANNEL:
            return [(PORT_LINK, NULL_CHANNEL, b"")]
        return []

    def _platform(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        if channel == 0:
            if payload[0] == _PLATFORM_REQUEST_ARMING:
                self._request_arming(bool(payload[1]))
            return [(PORT_PLATFORM, 0, payload)]
        if channel != 1:
            return []
        command = payload[0]
        if command == 0:
            return [(PORT_PLATFORM, 1, struct.pack("<Bi", 0, PROTOCOL_VERSION))]
        texts = {1: FIRMWARE_VERSION, 2: DEVICE_TYPE_NAME}
        if command in texts:
            return [(PORT_PLATFORM, 1, bytes([command]) + texts[command].encode("ascii"))]
        return []

    def _memory(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        if channel == 0 and payload[0] == 1:
            return [(PORT_MEM, 0, bytes([1, 0]))]
        return []

    def _log(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        if channel == 0:
            return [(PORT_LOG, 0, toc_reply(LOG_TOC, payload))]
        if channel == 1:
            return [(PORT_LOG, 1, self._log_blocks.control(payload, now_s))]
        return []

    def _param(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        replies, written = self._params.handle(channel, payload)
        for name in written:
            self._parameter_written(name, now_s)
        return replies

    def _parameter_written(self, full_name: str, now_s: float) -> None:
        """The firmware's reaction to a written parameter (its parameter callbacks)."""
        if full_name == "kalman.resetEstimation" and self._params.value(full_name) != 0:
            self._reset_s = now_s
            self._params.set(full_name, 0)
        elif full_name == "stabilizer.stop" and self._params.value(full_name) != 0:
            self.commander.stop()

    def _generic_commander(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        if channel == 1:
            if payload[0] == 0:
                remain_ms = struct.unpack_from("<I", payload, 1)[0]
                self.commander.notify_setpoint_stop(now_s, remain_ms / 1000.0)
            return []
        if channel != 0:
            return []
        setpoint = decode_generic_setpoint(payload)
        self.counters.setpoints += 1
        if setpoint is None:
            log.debug("drone %d: unsupported setpoint type %d ignored", self.index, payload[0])
        elif isinstance(setpoint, StopSetpoint):
            self.commander.stop()
        else:
            position, velocity, integrate = setpoint
            self.commander.low_level(now_s, position, velocity, integrate, self._position_m)
        return []

    def _legacy_commander(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        self.counters.setpoints += 1
        thrust = struct.unpack_from("<fffH", payload)[3]
        if thrust == 0:
            self.commander.stop()
        else:
            log.debug(
                "drone %d: attitude (roll/pitch/thrust) setpoints are not emulated", self.index
            )
        return []

    def _high_level(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        self.counters.high_level_commands += 1
        command = decode_high_level(payload)
        if command is None:
            log.debug("drone %d: high-level command %d ignored", self.index, payload[0])
            return []
        if command.group_mask != 0 and command.group_mask & self._group_mask == 0:
            return []
        if command.kind == "group":
            self._group_mask = int(command.values[0])
        elif command.kind == "stop":
            self.commander.stop()
        else:
            self._fly_high_level(command, now_s)
        return []

    def _fly_high_level(self, command: HighLevelCommand, now_s: float) -> None:
        x_m, y_m, z_m, duration_s = command.values
        if not (finite(x_m, y_m, z_m, duration_s) and duration_s > 0):
            log.warning(
                "drone %d: high-level %s with a bad target or duration ignored",
                self.index,
                command.kind,
            )
            return
        self.commander.high_level(
            now_s,
            np.array([x_m, y_m, z_m]),
            duration_s,
            self._position_m,
            relative=command.relative,
            linear=command.linear,
            vertical=command.kind in ("takeoff", "land"),
            lands=command.kind == "land",
        )

    def _localization(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        if channel == 0:
            self._extpos(struct.unpack_from("<fff", payload), None)
            return []
        kind = payload[0]
        if kind == LOC_EXT_POSE:
            values = struct.unpack_from("<7f", payload, 1)
            self._extpos(values[:3], values[3:])
        elif kind == LOC_EMERGENCY_STOP:
            self._emergency_stop()
        elif kind == LOC_EMERGENCY_STOP_WATCHDOG:
            self._watchdog_deadline_s = now_s + EMERGENCY_WATCHDOG_S
        return []

    def _extpos(self, position: tuple[float, ...], quat: tuple[float, ...] | None) -> None:
        self.counters.extpos += 1
        self._last_extpos = (float(position[0]), float(position[1]), float(position[2]))
        if quat is not None:
            self._last_quat = (float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3]))

    def _supervisor(self, channel: int, payload: bytes, now_s: float) -> list[Reply]:
        command = payload[0]
        if channel == 0 and command == _SV_GET_STATE_BITFIELD:
            return [
                (
                    PORT_SUPERVISOR,
                    0,
                    struct.pack("<BH", _SV_RESPONSE | command, self.supervisor_info(now_s)),
                )
            ]
        if channel != 1:
            return []
        if command == _SV_ARM:
            success = self._request_arming(bool(payload[1]))
            return [(PORT_SUPERVISOR, 1, bytes([_SV_RESPONSE | command, success, self._armed]))]
        if command == _SV_RECOVER:
            return [(PORT_SUPERVISOR, 1, bytes([_SV_RESPONSE | command, 1, 1]))]
        if command == _SV_EMERGENCY_STOP:
            self._emergency_stop()
        elif command == _SV_EMERGENCY_STOP_WATCHDOG:
            self._watchdog_deadline_s = now_s + EMERGENCY_WATCHDOG_S
        return []

    def _request_arming(self, arm: bool) -> bool:
        """Arm or disarm; arming fails while locked. Disarming cuts the motors."""
        if arm and self._locked:
            return False
        self._armed = arm
        if not arm:
            self.commander.stop()
        return True

    def _emergency_stop(self) -> None:
        """Motors off and locked: the drone will not arm again until the emulator restarts."""
        self._locked, self._armed = True, False
        self._watchdog_deadline_s = math.inf
        self.commander.stop()

    def supervisor_info(self, now_s: float) -> int:
        """The ``supervisor.info`` bitfield now."""
        trajectory = self.commander.trajectory
        hl_active = self.commander.mode is Mode.HIGH_LEVEL and trajectory is not None
        flags = {
            "can_be_armed": not self._locked,
            "is_armed": self._armed,
            "can_fly": self._armed and not self._locked,
            "is_flying": self._motors_on and self._airborne,
            "is_locked": self._locked,
            "hl_control_active": hl_active,
            "hl_traj_finished": trajectory is not None and trajectory.finished(now_s),
            "hl_control_disabled": trajectory is None,
        }
        return sum(1 << SUPERVISOR_BITS[name] for name, on in flags.items() if on)

    def _variance_m2(self) -> float:
        age_s = max(0.0, self._now_s - self._reset_s)
        return VARIANCE_AFTER_RESET_M2 * math.exp(-age_s / VARIANCE_DECAY_S) + VARIANCE_CONVERGED_M2

    def _pm_state(self) -> int:
        low_v = self._params.value("pm.lowVoltage") + LOW_POWER_MARGIN_V
        return 3 if self._battery_v < low_v else 0

    def _battery_level(self) -> float:
        fraction = (self._battery_v - EMPTY_BATTERY_V) / (FULL_BATTERY_V - EMPTY_BATTERY_V)
        return 100.0 * min(1.0, max(0.0, fraction))

    def _extpos_axis(self, axis: int) -> float:
        return self._last_extpos[axis] if self._last_extpos is not None else 0.0

    def _target_axis(self, axis: int) -> float:
        target = self.commander.target_m
        return float(target[axis]) if target is not None else 0.0

    def _log_getters(self) -> list[Callable[[], float]]:
        """One reader per log TOC id, each reading the latest state."""
        getters: dict[str, Callable[[], float]] = {
            "stateEstimate.x": lambda: float(self._position_m[0]),
            "stateEstimate.y": lambda: float(self._position_m[1]),
            "stateEstimate.z": lambda: float(self._position_m[2]),
            "stateEstimate.vx": lambda: float(self._velocity_mps[0]),
            "stateEstimate.vy": lambda: float(self._velocity_mps[1]),
            "stateEstimate.vz": lambda: float(self._velocity_mps[2]),
            "stateEstimate.roll": lambda: math.degrees(float(self._attitude_rad[0])),
            "stateEstimate.pitch": lambda: math.degrees(float(self._attitude_rad[1])),
            "stateEstimate.yaw": lambda: 0.0,
            "pm.vbat": lambda: self._battery_v,
            "pm.state": lambda: float(self._pm_state()),
            "pm.batteryLevel": self._battery_level,
            "radio.rssi": lambda: float(RSSI_DBM),
            "radio.isConnected": lambda: 1.0,
            "kalman.varPX": self._variance_m2,
            "kalman.varPY": self._variance_m2,
            "kalman.varPZ": self._variance_m2,
            "supervisor.info": lambda: float(self.supervisor_info(self._now_s)),
            "locSrv.x": lambda: self._extpos_axis(0),
            "locSrv.y": lambda: self._extpos_axis(1),
            "locSrv.z": lambda: self._extpos_axis(2),
            "ctrltarget.x": lambda: self._target_axis(0),
            "ctrltarget.y": lambda: self._target_axis(1),
            "ctrltarget.z": lambda: self._target_axis(2),
        }
        return [getters[entry.full_name] for entry in LOG_TOC.entries]
