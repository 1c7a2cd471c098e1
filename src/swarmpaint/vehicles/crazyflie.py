"""Real Crazyflies over cflib: the :class:`VehicleBackend` that flies the fleet the simulator flies.

One drone per URI (``crazyflie.uris``): a Crazyradio ``radio://`` link, or ``udp://`` to Bitcraze's
software-in-the-loop firmware or SwarmPaint's emulator (:mod:`swarmpaint.vehicles.emulator`). The
fleet, its potential field and safety filter run unchanged; this backend only carries their
setpoints to the drones and the drones' state back:

- :meth:`CrazyflieBackend.open` opens every link at once and waits (``crazyflie.connect_timeout_s``)
  until each is fully connected, naming every URI that did not answer before anything flies; then
  per drone it sets the estimator and controller, enables the high-level commander, starts two log
  blocks (position and velocity at ``crazyflie.log_rate_hz``; battery, link and estimator
  variance at 10 Hz), arms, resets the estimator and waits for it to converge;
- each control tick streams one full-state setpoint (position and feed-forward velocity) per
  active drone; a drone the fleet deactivates gets a stop setpoint (motors off on the floor);
- a drone that sends no state for ``crazyflie.link_timeout_s`` is *lost*: it stays where it was
  last seen, as an obstacle to the others (its firmware's setpoint timeout lands it); a drone
  whose battery falls below ``crazyflie.land_battery_v`` in flight is handed to its high-level
  commander, which lands it. Both are reported as ``withdrawn`` in the state, and the fleet
  carries on, hovers or lands (``swarm.on_drone_lost``);
- with motion capture (``mocap.type``), each drone's pose goes to it as external pose as each
  frame arrives; a drone whose pose is older than ``mocap.lost_after_s`` in flight sets the
  state's ``land_reason`` and the fleet lands every drone;
- :meth:`close` lands any drone still in the air through its high-level commander, then stops
  every motor that can still be reached and closes the links.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarmpaint.config import CONTROLLERS, ESTIMATORS, Config
from swarmpaint.errors import ConfigError, DeviceError
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleState, check_setpoints
from swarmpaint.vehicles.clock import Clock, TickPacer, WallClock
from swarmpaint.vehicles.mocap import MocapStream, body_names

log = logging.getLogger(__name__)

AIRBORNE_ABOVE_M = 0.05
"""A drone whose estimated height is above this [m] counts as airborne."""
STATUS_PERIOD_MS = 100
"""Period of the battery / link / estimator log block [ms]."""
STALE_STATUS_S = 1.5 * STATUS_PERIOD_MS / 1000
"""Estimator variances that arrive this soon after a reset [s] may predate it: ignored."""
LOW_POWER_STATE = 3
"""``pm.state`` of a battery that is nearly empty."""
FULL_STATE_LIMIT_M = 32.0
"""Full-state setpoints carry millimetres in 16 bits: positions within this [m] of the origin."""
HL_LAND_SPEED_MPS = 0.3
"""Descent speed of a landing handed to a drone's high-level commander [m/s]."""
_POSE_LOG = ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z")
_VELOCITY_LOG = ("stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz")
_STATUS_LOG = ("pm.vbat", "pm.state", "radio.rssi", "kalman.varPX", "kalman.varPY", "kalman.varPZ")


@dataclass(frozen=True)
class DroneInfo:
    """What a drone reported when it connected."""

    uri: str
    protocol_version: int
    firmware_revision: str


def init_drivers() -> None:
    """Load cflib's link drivers once (cflib appends them again on every call)."""
    import cflib.crtp

    if not cflib.crtp.CLASSES:
        cflib.crtp.init_drivers()


def stop_link_statistics(cf: Any) -> None:
    """Stop cflib's link-latency ping thread before a link closes: a ping sent on the closing
    socket makes that thread try to join itself (a traceback on stderr)."""
    cf.link_statistics.stop()


def toc_cache_dir(configured: str) -> str | None:
    """The folder for cflib's table cache (``crazyflie.toc_cache_dir``), made if needed; None
    (no cache: every link downloads its tables) when it cannot be made."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = Path(configured) if configured else base / "swarmpaint" / "crazyflie"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        log.info(
            "no Crazyflie table cache in %s (%s): tables are downloaded each time", folder, exc
        )
        return None
    return str(folder)


def scan() -> list[str]:
    """URIs of the Crazyflies in reach: cflib's scan of the Crazyradio, USB and udp ports
    19850-19859 (where Bitcraze's simulation and SwarmPaint's emulator listen)."""
    init_drivers()
    import cflib.crtp

    return [str(found[0]) for found in cflib.crtp.scan_interfaces()]


class CrazyflieBackend:
    """The Crazyflies of ``cfg.crazyflie.uris`` (or ``uris``) behind the :class:`VehicleBackend` calls.

    ``clock`` paces :meth:`advance` (a :class:`WallClock`: radios fly in real time).
    """

    def __init__(
        self,
        cfg: Config,
        uris: Sequence[str] | None = None,
        clock: Clock | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self._uris = list(cfg.crazyflie.uris if uris is None else uris)
        if not self._uris:
            raise ConfigError(
                "no Crazyflie to fly: list one URI per drone in [crazyflie] uris or with --uris "
                "(e.g. radio://0/80/2M/E7E7E7E701; swarmpaint crazyflie scan finds them)"
            )
        half_extent_m = max(cfg.zone.size_x_m, cfg.zone.size_y_m) / 2
        if max(half_extent_m, cfg.zone.size_z_m) > FULL_STATE_LIMIT_M:
            raise ConfigError(
                f"zone of {cfg.zone.size_x_m} x {cfg.zone.size_y_m} x {cfg.zone.size_z_m} m: "
                f"Crazyflie setpoints reach {FULL_STATE_LIMIT_M:g} m from the origin; use a "
                "smaller zone"
            )
        self._cfg = cfg
        self._clock: Clock = clock if clock is not None else WallClock()
        self._monotonic = monotonic
        n = len(self._uris)
        self._lock = threading.Condition()
        self._p = np.zeros((n, 3))
        self._v = np.zeros((n, 3))
        self._seen_s = np.full(n, -np.inf)
        self._vbat_v = np.full(n, np.nan)
        self._pm_state = np.zeros(n, dtype=int)
        self._rssi = np.zeros(n, dtype=int)
        self._variance_m2 = np.full((n, 3), np.inf)
        self._variance_from_s = -np.inf
        self._lost = np.zeros(n, dtype=bool)
        self._self_landing = np.zeros(n, dtype=bool)
        self._streaming = np.zeros(n, dtype=bool)
        self._connected = np.zeros(n, dtype=bool)
        self._problems: list[str | None] = [None] * n
        self._cfs: list[Any] = []
        self._info: list[DroneInfo] = []
        self._mocap: MocapStream | None = None
        self._pacer = TickPacer(self._clock)
        self._is_open = False

    @property
    def n_drones(self) -> int:
        """Number of drones (one per URI)."""
        return len(self._uris)

    @property
    def is_simulated(self) -> bool:
        """False: real drones (or firmware that treats itself as one)."""
        return False

    @property
    def uris(self) -> list[str]:
        """The drones' URIs, in drone order."""
        return list(self._uris)

    @property
    def mocap(self) -> MocapStream | None:
        """The motion-capture stream (with ``mocap.type`` set, after :meth:`open`)."""
        return self._mocap

    @property
    def batteries_v(self) -> FloatArray:
        """``(n,)`` each drone's latest battery voltage [V]; NaN before its first report."""
        with self._lock:
            return self._vbat_v.copy()

    @property
    def info(self) -> list[DroneInfo]:
        """Protocol and firmware of each drone (after :meth:`open`)."""
        return list(self._info)

    def open(self) -> None:
        """Connect every drone, configure, arm and converge it; DeviceError naming each URI that
        did not connect (every link is closed again then)."""
        init_drivers()
        from cflib.crazyflie import Crazyflie

        cache = toc_cache_dir(self._cfg.crazyflie.toc_cache_dir)
        self._cfs = [Crazyflie(rw_cache=cache) for _ in self._uris]
        try:
            self._connect_all()
            self._info = [self._setup(i, cf) for i, cf in enumerate(self._cfs)]
            self._wait_for_state()
            self._start_mocap()
            self._reset_estimators()
        except BaseException:
            self._close_links()
            raise
        self._pacer.restart()
        self._is_open = True

    def problems(self) -> list[str]:
        """The pre-flight check: one line per drone with a link down, a battery below
        ``crazyflie.min_battery_v``, an estimator that has not converged, or no motion-capture
        pose; [] when every drone is ready."""
        cf = self._cfg.crazyflie
        lines: list[str] = []
        with self._lock:
            self._update_faults()
            ages = self._mocap.ages_s() if self._mocap is not None else None
            for i, uri in enumerate(self._uris):
                if self._lost[i]:
                    lines.append(f"{uri}: link down ({self._problems[i] or 'no state'})")
                    continue
                if not self._vbat_v[i] >= cf.min_battery_v:
                    lines.append(
                        f"{uri}: battery {self._vbat_v[i]:.2f} V is below crazyflie.min_battery_v"
                        f" = {cf.min_battery_v} V: charge or swap it"
                    )
                if not np.all(self._variance_m2[i] < cf.converged_variance_m2):
                    lines.append(
                        f"{uri}: position estimate has not converged (variance "
                        f"{np.max(self._variance_m2[i]):.2g} m^2 > "
                        f"{cf.converged_variance_m2:g}): keep it still, check the positioning system"
                    )
                if ages is not None and not ages[i] <= self._cfg.mocap.lost_after_s:
                    name = body_names(self._cfg.mocap, self.n_drones)[i]
                    lines.append(
                        f"{uri}: motion capture does not see rigid body {name!r}: check its "
                        "markers and mocap.rigid_bodies"
                    )
        return lines

    def state(self) -> VehicleState:
        """The latest logged state; withdrawn drones at their last position."""
        with self._lock:
            self._update_faults()
            withdrawn = self._lost | self._self_landing
            return VehicleState(
                time_s=self._clock.now_s(),
                positions_m=self._p.copy(),
                velocities_mps=np.where(self._lost[:, None], 0.0, self._v),
                airborne=(self._p[:, 2] > AIRBORNE_ABOVE_M) & ~self._lost,
                withdrawn=withdrawn if withdrawn.any() else None,
                land_reason=self._mocap_lost(),
            )

    def send_setpoints(
        self, positions_m: FloatArray, velocities_mps: FloatArray, active: BoolArray
    ) -> None:
        """One full-state setpoint to each active drone, a stop setpoint to a drone just made
        inactive; withdrawn drones get nothing."""
        p, v, a = check_setpoints(self.n_drones, positions_m, velocities_mps, active)
        with self._lock:
            mine = ~(self._lost | self._self_landing)
        for i in np.flatnonzero(mine & a):
            self._cfs[i].commander.send_full_state_setpoint(
                p[i], v[i], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, 0.0
            )
        for i in np.flatnonzero(mine & ~a & self._streaming):
            self._cfs[i].commander.send_stop_setpoint()
        self._streaming = mine & a

    def advance(self, dt_s: float) -> None:
        """Wait for the next control tick on the clock (never bursts to catch up when late)."""
        self._pacer.wait(dt_s)

    def stop_motors(self) -> None:
        """Emergency stop of every drone still reachable: motors off at once."""
        for i, cf in enumerate(self._cfs):
            if not self._lost[i]:
                cf.supervisor.send_emergency_stop()
                cf.commander.send_stop_setpoint()
        self._streaming[:] = False

    def close(self) -> None:
        """Land whatever still flies through its high-level commander, stop every motor that can
        be reached, close every link. Idempotent."""
        if not self._is_open:
            return
        self._is_open = False
        try:
            self._land_airborne()
        finally:
            if self._mocap is not None:
                self._mocap.stop()
            self._close_links()

    def __enter__(self) -> CrazyflieBackend:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _connect_all(self) -> None:
        """Open every link at once; DeviceError naming each URI not fully connected in time."""
        done = [threading.Event() for _ in self._cfs]
        failures: dict[int, str] = {}

        def failed(i: int) -> Callable[[str, str], None]:
            def record(uri: str, message: str) -> None:
                failures[i] = _first_lines(message)
                done[i].set()

            return record

        for i, (cf, uri) in enumerate(zip(self._cfs, self._uris, strict=True)):
            cf.fully_connected.add_callback(lambda _uri, e=done[i]: e.set())
            cf.connection_failed.add_callback(failed(i))
            cf.connection_lost.add_callback(self._on_lost(i))
            cf.open_link(uri)
        deadline_s = self._monotonic() + self._cfg.crazyflie.connect_timeout_s
        for event in done:
            event.wait(max(0.0, deadline_s - self._monotonic()))
        self._connected = np.array([e.is_set() and i not in failures for i, e in enumerate(done)])
        lines = [
            f"{uri}: {failures[i]}"
            if i in failures
            else f"{uri}: no answer within crazyflie.connect_timeout_s = "
            f"{self._cfg.crazyflie.connect_timeout_s:g} s"
            for i, uri in enumerate(self._uris)
            if i in failures or not done[i].is_set()
        ]
        if lines:
            raise DeviceError(
                f"{len(lines)} of {self.n_drones} Crazyflies did not connect; nothing took off "
                "(check each is switched on, on its radio channel and address, or that its "
                "emulator runs):\n" + "\n".join(f"  - {line}" for line in lines)
            )

    def _on_lost(self, i: int) -> Callable[[str, str], None]:
        def lost(uri: str, message: str) -> None:
            with self._lock:
                if not self._lost[i]:
                    log.warning("%s: link lost: %s", uri, _first_lines(message))
                self._problems[i] = "link lost"
                self._lost[i] = True

        return lost

    def _setup(self, i: int, cf: Any) -> DroneInfo:
        """Controller, estimator, high-level commander, log blocks and arming of drone ``i``."""
        from cflib.crazyflie.log import LogConfig

        ccfg = self._cfg.crazyflie
        cf.param.set_value("stabilizer.estimator", ESTIMATORS[ccfg.estimator])
        cf.param.set_value("stabilizer.controller", CONTROLLERS[ccfg.controller])
        cf.param.set_value("commander.enHighLevel", 1)
        state = LogConfig(name="swarmpaint_state", period_in_ms=round(1000 / ccfg.log_rate_hz))
        for name in (*_POSE_LOG, *_VELOCITY_LOG):
            state.add_variable(name, "float")
        status = LogConfig(name="swarmpaint_status", period_in_ms=STATUS_PERIOD_MS)
        for name in _STATUS_LOG:
            status.add_variable(name)
        for block, receive in ((state, self._on_state(i)), (status, self._on_status(i))):
            cf.log.add_config(block)
            block.data_received_cb.add_callback(receive)
            block.start()
        cf.supervisor.send_arming_request(True)
        revision = cf.param.get_value("firmware.revision0")
        return DroneInfo(self._uris[i], cf.platform.get_protocol_version(), f"{int(revision):08x}")

    def _on_state(self, i: int) -> Callable[[int, dict[str, float], Any], None]:
        def receive(_timestamp_ms: int, data: dict[str, float], _block: Any) -> None:
            with self._lock:
                if self._lost[i]:
                    return
                self._p[i] = [data[name] for name in _POSE_LOG]
                self._v[i] = [data[name] for name in _VELOCITY_LOG]
                self._seen_s[i] = self._monotonic()
                self._lock.notify_all()

        return receive

    def _on_status(self, i: int) -> Callable[[int, dict[str, float], Any], None]:
        def receive(_timestamp_ms: int, data: dict[str, float], _block: Any) -> None:
            with self._lock:
                self._vbat_v[i] = data["pm.vbat"]
                self._pm_state[i] = int(data["pm.state"])
                self._rssi[i] = int(data["radio.rssi"])
                if self._monotonic() >= self._variance_from_s:  # not a sample from before a reset
                    self._variance_m2[i] = [data[f"kalman.varP{axis}"] for axis in "XYZ"]
                self._lock.notify_all()

        return receive

    def _wait_for_state(self) -> None:
        """Until every drone has sent its state once; DeviceError naming those that did not."""
        timeout_s = self._cfg.crazyflie.connect_timeout_s
        with self._lock:
            self._lock.wait_for(lambda: bool(np.all(np.isfinite(self._seen_s))), timeout_s)
            silent = [u for u, s in zip(self._uris, self._seen_s, strict=True) if np.isinf(s)]
        if silent:
            raise DeviceError(
                f"connected but no state logged within {timeout_s:g} s from: {', '.join(silent)}; "
                "check its firmware has the stateEstimate log group"
            )

    def _reset_estimators(self) -> None:
        """Reset every Kalman estimator, then wait (``crazyflie.converge_timeout_s`` at most)
        until each position variance is below ``crazyflie.converged_variance_m2``. A drone that
        does not converge is reported by :meth:`problems`, which refuses its take-off."""
        ccfg = self._cfg.crazyflie
        if ccfg.estimator != "kalman":
            with self._lock:
                self._variance_m2[:] = 0.0
            return
        for cf in self._cfs:
            cf.param.set_value("kalman.resetEstimation", 1)
            cf.param.set_value("kalman.resetEstimation", 0)
        with self._lock:  # a status sample taken before the reset may still be on its way
            self._variance_m2[:] = np.inf
            self._variance_from_s = self._monotonic() + STALE_STATUS_S
        limit = ccfg.converged_variance_m2
        with self._lock:
            converged = self._lock.wait_for(
                lambda: bool(np.all(self._variance_m2 < limit)), ccfg.converge_timeout_s
            )
        if not converged:
            log.warning("position estimators not converged within %g s", ccfg.converge_timeout_s)

    def _start_mocap(self) -> None:
        mocap = self._cfg.mocap
        if mocap.type == "none":
            return
        names = body_names(mocap, self.n_drones)
        if len(names) != self.n_drones:
            raise ConfigError(
                f"mocap.rigid_bodies names {len(names)} bodies for {self.n_drones} Crazyflies: "
                "give one per drone, in the order of the URIs"
            )
        cfg = self._cfg.mocap
        cfs = self._cfs

        def send(i: int, position_m: FloatArray, quaternion: FloatArray) -> None:
            if cfg.send_orientation:
                cfs[i].extpos.send_extpose(*position_m, *quaternion)
            else:
                cfs[i].extpos.send_extpos(*position_m)

        self._mocap = MocapStream(mocap, names, send, self._monotonic)
        self._mocap.start(self._cfg.crazyflie.connect_timeout_s)

    def _update_faults(self) -> None:
        """Mark silent links lost and hand low-battery drones in flight to their own landing.
        Called with the lock held."""
        silent = self._monotonic() - self._seen_s > self._cfg.crazyflie.link_timeout_s
        for i in np.flatnonzero(silent & ~self._lost):
            log.warning(
                "%s: no state for %.2f s: drone lost (its setpoint timeout lands it)",
                self._uris[i],
                self._monotonic() - self._seen_s[i],
            )
            self._problems[i] = "no state"
        self._lost |= silent
        low = (self._vbat_v < self._cfg.crazyflie.land_battery_v) | (
            self._pm_state == LOW_POWER_STATE
        )
        flying = self._p[:, 2] > AIRBORNE_ABOVE_M
        for i in np.flatnonzero(low & flying & self._streaming & ~self._lost & ~self._self_landing):
            log.warning(
                "%s: battery %.2f V in flight: it lands on its own", self._uris[i], self._vbat_v[i]
            )
            self._hand_over_landing(int(i))
            self._self_landing[i] = True

    def _hand_over_landing(self, i: int) -> None:
        """Drone ``i`` lands through its high-level commander, from where it is."""
        cf = self._cfs[i]
        duration_s = max(1.0, float(self._p[i, 2]) / HL_LAND_SPEED_MPS)
        cf.commander.send_notify_setpoint_stop()
        cf.high_level_commander.land(0.0, duration_s)

    def _mocap_lost(self) -> str | None:
        """Why the swarm must land when a flying drone's pose is too old; None otherwise."""
        if self._mocap is None:
            return None
        ages = self._mocap.ages_s()
        flying = (self._p[:, 2] > AIRBORNE_ABOVE_M) & ~self._lost
        late = flying & (ages > self._cfg.mocap.lost_after_s)
        if not late.any():
            return None
        i = int(np.flatnonzero(late)[0])
        return (
            f"motion capture lost {self._uris[i]} for {min(ages[i], 1e3):.2f} s "
            f"(mocap.lost_after_s = {self._cfg.mocap.lost_after_s:g} s)"
        )

    def _land_airborne(self) -> None:
        """Hand every airborne, reachable drone to its high-level commander's landing and wait
        (bounded by the highest one's descent) until they are down."""
        with self._lock:
            self._update_faults()
            up = (self._p[:, 2] > AIRBORNE_ABOVE_M) & ~self._lost
            for i in np.flatnonzero(up & ~self._self_landing):
                log.warning("%s: still airborne at close: landing it", self._uris[i])
                self._hand_over_landing(int(i))
            self._self_landing |= up
            wait_s = 2.0 + float(np.max(self._p[up, 2], initial=0.0)) / HL_LAND_SPEED_MPS
            self._lock.wait_for(
                lambda: bool(np.all((self._p[:, 2] <= AIRBORNE_ABOVE_M) | self._lost)), wait_s
            )

    def _close_links(self) -> None:
        """Stop every reachable motor and close each link (cflib sends a zero setpoint first)."""
        for i, cf in enumerate(self._cfs):
            try:
                if self._connected[i] and not self._lost[i] and cf.link is not None:
                    cf.commander.send_stop_setpoint()
                    cf.supervisor.send_arming_request(False)
                stop_link_statistics(cf)
                cf.close_link()
            except Exception:  # a link that is already gone cannot fail the others' close
                log.exception("%s: closing the link failed", self._uris[i])
        self._cfs = []


def _first_lines(message: str) -> str:
    """cflib's error text (a message, an ``Exception:`` line, a traceback) as one line."""
    lines = [line.strip() for line in message.strip().splitlines() if line.strip()]
    head = lines[0] if lines else "failed"
    cause = next((line for line in lines if line.startswith("Exception:")), "")
    cause = cause.removeprefix("Exception:").strip()
    return f"{head} ({cause})" if cause and cause not in head else head
