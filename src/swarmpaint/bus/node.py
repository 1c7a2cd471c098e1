"""A node: the process that owns some of a swarm's drones (a radio's, or a slice of a simulated swarm).

It connects to the bus, declares a liveliness token naming its drones (``offset``, ``count``,
swarm-wide indices), and at the control rate flies the latest setpoints the flight process sent,
then publishes its drones' measured state. It never trusts a silent flight process:

- setpoints older than ``bus.hold_after_s`` -> every airborne drone hovers where it is;
- older than ``bus.land_after_s`` (or none ever came) -> airborne drones descend at
  ``vehicle.landing_speed_mps`` and their motors stop on the floor;
- setpoints out of order (a sequence number not above the last one applied) are dropped;
- setpoints outside the node's own geofence (its configured ``zone``; the floor target of a
  landing allowed) are clamped onto it, and a velocity outwards is dropped where the setpoint
  or the drone is outside; this is logged. A peer that writes setpoints in the flight process's
  place still cannot fly a drone out of the zone.

On exit (``Ctrl-C``, ``SIGTERM``) it lands what still flies the same way before closing its
backend.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmpaint.bus import messages
from swarmpaint.bus.zenoh_session import (
    check_name,
    node_token_key,
    open_session,
    setpoints_key,
    state_key,
    stop_key,
)
from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.safety import geofence_bounds
from swarmpaint.vehicles.backend import FloatArray, VehicleBackend

log = logging.getLogger(__name__)

FLOOR_TARGET_M = -0.1
"""A landing's height setpoint ends this far below the floor [m], so the thrust drops."""
PROBLEMS_EVERY_TICKS = 25
"""The node re-runs its backend's pre-flight check every this many ticks (twice a second)."""
CLAMPED_LOG_EVERY_S = 5.0
"""Setpoints clamped onto the geofence are logged at most once in this long [s], with a count."""


@dataclass
class NodeCounters:
    """What a node received and dropped (for its log and its tests)."""

    applied: int = 0
    out_of_order: int = 0
    malformed: int = 0
    foreign: int = 0
    """Setpoints for other drones than this node's."""
    stops_dropped: int = 0
    """Stop messages dropped: malformed, or not newer than the last setpoints."""


class _Latest:
    """The newest setpoints, with the time they came, written by Zenoh's thread."""

    def __init__(
        self, offset: int, count: int, monotonic: Callable[[], float], renumber_after_s: float
    ) -> None:
        self._lock = threading.Lock()
        self._offset, self._count = offset, count
        self._monotonic = monotonic
        self._renumber_after_s = renumber_after_s
        """After this long without setpoints, lower numbers are taken: a new flight process
        counts from 1 (before, the node ignored it until its count passed the old one's)."""
        self.msg: messages.Setpoints | None = None
        self.received_s = -np.inf
        self.counters = NodeCounters()
        self.stop = threading.Event()

    def on_setpoints(self, payload: bytes) -> None:
        try:
            msg = messages.decode_setpoints(payload)
        except InputDataError as exc:
            self.counters.malformed += 1
            log.debug("dropped a malformed setpoints message: %s", exc)
            return
        with self._lock:
            if msg.offset != self._offset or msg.positions_m.shape[0] != self._count:
                self.counters.foreign += 1
            elif self.msg is not None and msg.seq <= self.msg.seq and not self._renumbered(msg):
                self.counters.out_of_order += 1
            else:
                self.msg = msg
                self.received_s = self._monotonic()
                self.counters.applied += 1

    def _renumbered(self, msg: messages.Setpoints) -> bool:
        """Whether ``msg``, numbered below the last, starts a new count (lock held)."""
        silent_s = self._monotonic() - self.received_s
        if silent_s <= self._renumber_after_s:
            return False
        assert self.msg is not None
        log.warning(
            "setpoints numbered from %d after %.1f s without any (the last was %d): a new flight "
            "process, followed", msg.seq, silent_s, self.msg.seq,
        )  # fmt: skip
        return True

    def on_stop(self, payload: bytes) -> None:
        """The flight's stop-motors message: applied when well-formed and newer than the last
        setpoints (the flight numbers both from one counter), so that a stray or replayed
        message never drops drones out of the air."""
        try:
            header = messages.decode_stop(payload)
        except InputDataError as exc:
            self.counters.stops_dropped += 1
            log.warning("dropped a malformed stop message: %s", exc)
            return
        with self._lock:
            if self.msg is not None and header.seq <= self.msg.seq:
                self.counters.stops_dropped += 1
                log.warning("dropped a stop message older than the last setpoints")
                return
        self.stop.set()

    def get(self) -> tuple[messages.Setpoints | None, float]:
        with self._lock:
            return self.msg, self._monotonic() - self.received_s


class Node:
    """Drones ``offset .. offset + count - 1`` of ``cfg.bus.swarm``, flown by ``backend``."""

    def __init__(
        self,
        cfg: Config,
        name: str,
        offset: int,
        backend: VehicleBackend,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self._cfg = cfg
        self._name = check_name(name, "node name")
        self._swarm = check_name(cfg.bus.swarm, "bus.swarm")
        self._offset = offset
        self._backend = backend
        self._monotonic = monotonic
        self._latest = _Latest(offset, backend.n_drones, monotonic, cfg.bus.hold_after_s)
        self._hold_m: FloatArray | None = None
        self._descent_m: FloatArray | None = None
        self._landing = False
        """True from a landing's start (flight silent) until every drone is down."""
        self._seq = 0
        self._fence_lo_m, self._fence_hi_m = geofence_bounds(cfg.zone)
        self._fence_lo_m[2] = FLOOR_TARGET_M
        self._clamped_logged_s = -np.inf
        self._clamped_unlogged = 0

    @property
    def counters(self) -> NodeCounters:
        """Setpoints applied and dropped so far."""
        return self._latest.counters

    def run(self, stop: threading.Event) -> None:
        """Serve until ``stop`` is set, then land what flies and close."""
        bus = self._cfg.bus
        n = self._backend.n_drones
        session = open_session(bus, listen=False)
        try:
            subscriber = session.declare_subscriber(
                setpoints_key(self._swarm, self._name),
                lambda sample: self._latest.on_setpoints(sample.payload.to_bytes()),
            )
            stopper = session.declare_subscriber(
                stop_key(self._swarm),
                lambda sample: self._latest.on_stop(sample.payload.to_bytes()),
            )
            publisher = session.declare_publisher(state_key(self._swarm, self._name))
            self._backend.open()
            try:
                token = session.liveliness().declare_token(
                    node_token_key(self._swarm, self._name, self._offset, n, secrets.token_hex(4))
                )
                log.info(
                    "node %s: drones %d-%d on the bus",
                    self._name,
                    self._offset,
                    self._offset + n - 1,
                )
                interrupted: KeyboardInterrupt | None = None
                try:
                    self._loop(publisher, stop)
                except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: land first
                    interrupted = exc
                self._land(publisher)
                token.undeclare()
                if interrupted is not None:
                    raise interrupted
            finally:
                self._backend.close()
            subscriber.undeclare()
            stopper.undeclare()
        finally:
            session.close()

    def _loop(self, publisher: object, stop: threading.Event) -> None:
        dt_s = 1.0 / self._cfg.swarm.control_rate_hz
        ticks = 0
        problems: list[str] = []
        while not stop.is_set():
            if self._latest.stop.is_set():
                log.warning("node %s: stop motors, as the flight process asked", self._name)
                self._backend.stop_motors()
                self._latest.stop.clear()
            if ticks % PROBLEMS_EVERY_TICKS == 0:
                problems = self._backend.problems()
            self._fly(dt_s)
            self._publish(publisher, problems)
            ticks += 1

    def _fly(self, dt_s: float) -> None:
        """One tick: the latest setpoints, or hover, or land (module docstring)."""
        state = self._backend.state()
        msg, age_s = self._latest.get()
        bus = self._cfg.bus
        if msg is not None and age_s <= bus.hold_after_s:
            self._hold_m = self._descent_m = None
            self._landing = False
            p, v = self._fenced(msg.positions_m, msg.velocities_mps, state.positions_m)
            a = msg.active
        elif msg is not None and age_s <= bus.land_after_s:
            if self._hold_m is None and state.airborne.any():
                log.warning("node %s: no setpoints for %.2f s: hovering", self._name, age_s)
            if self._hold_m is None:
                self._hold_m = state.positions_m.copy()
            p, v, a = self._hold_m, np.zeros_like(self._hold_m), state.airborne
        else:
            if self._landing and not state.airborne.any():
                log.warning("node %s: every drone landed", self._name)
                self._landing = False
            p, v, a = self._descend(state.positions_m, state.airborne, dt_s)
        self._backend.send_setpoints(p, v, a)
        self._backend.advance(dt_s)

    def _fenced(
        self, positions_m: FloatArray, velocities_mps: FloatArray, measured_m: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Setpoints kept to the geofence: positions clamped onto it, and no velocity outwards
        along an axis where the setpoint or the drone itself is outside (a velocity that
        pushes a drone past the fence from a setpoint inside it)."""
        lo_m, hi_m = self._fence_lo_m, self._fence_hi_m
        below = (positions_m < lo_m) | ((measured_m < lo_m) & (velocities_mps < 0.0))
        above = (positions_m > hi_m) | ((measured_m > hi_m) & (velocities_mps > 0.0))
        outside = (below | above).any(axis=1)
        if not outside.any():
            return positions_m, velocities_mps
        kept_mps = velocities_mps.copy()
        kept_mps[below] = np.maximum(kept_mps[below], 0.0)
        kept_mps[above] = np.minimum(kept_mps[above], 0.0)
        self._clamped_unlogged += int(outside.sum())
        now_s = self._monotonic()
        if now_s - self._clamped_logged_s >= CLAMPED_LOG_EVERY_S:
            first = int(np.flatnonzero(outside)[0])
            log.warning(
                "node %s: %d setpoint(s) that would leave the geofence kept to it (drone %d: "
                "setpoint %s m, velocity %s m/s); the flight process keeps its goals inside, so "
                "check that every process has the same zone and that no other peer writes "
                "setpoints", self._name, self._clamped_unlogged, self._offset + first,
                np.array2string(positions_m[first], precision=2),
                np.array2string(velocities_mps[first], precision=2),
            )  # fmt: skip
            self._clamped_logged_s, self._clamped_unlogged = now_s, 0
        return np.clip(positions_m, lo_m, hi_m), kept_mps

    def _descend(
        self, positions_m: FloatArray, airborne: np.ndarray, dt_s: float
    ) -> tuple[FloatArray, FloatArray, np.ndarray]:
        if self._descent_m is None:
            if airborne.any():
                log.warning("node %s: no setpoints: landing", self._name)
                self._landing = True
            self._descent_m = positions_m.copy()
        speed = self._cfg.vehicle.landing_speed_mps
        self._descent_m[:, 2] = np.maximum(self._descent_m[:, 2] - speed * dt_s, FLOOR_TARGET_M)
        velocities = np.zeros_like(positions_m)
        velocities[:, 2] = np.where(self._descent_m[:, 2] > FLOOR_TARGET_M, -speed, 0.0)
        return self._descent_m.copy(), velocities, airborne

    def _land(self, publisher: object) -> None:
        """Bring what still flies down (as after ``land_after_s``), publishing as it goes."""
        dt_s = 1.0 / self._cfg.swarm.control_rate_hz
        self._descent_m = None
        for _ in range(round(60.0 / dt_s)):
            state = self._backend.state()
            if not state.airborne.any():
                break
            p, v, a = self._descend(state.positions_m, state.airborne, dt_s)
            self._backend.send_setpoints(p, v, a)
            self._backend.advance(dt_s)
            self._publish(publisher, [])
        state = self._backend.state()
        motors_off = np.zeros(state.n_drones, dtype=bool)
        self._backend.send_setpoints(state.positions_m, state.velocities_mps, motors_off)

    def _publish(self, publisher: object, problems: list[str]) -> None:
        state = self._backend.state()
        n = state.n_drones
        withdrawn = state.withdrawn if state.withdrawn is not None else np.zeros(n, dtype=bool)
        self._seq += 1
        msg = messages.State(
            self._seq,
            self._monotonic(),
            self._offset,
            state.positions_m,
            state.velocities_mps,
            state.airborne,
            withdrawn,
            problems,
        )
        publisher.put(messages.encode_state(msg))  # type: ignore[attr-defined]
