"""The Crazyflie emulator: emulated Crazyflies behind cflib's ``udp://`` link, flying the simulator.

One UDP socket per drone (``udp://HOST:PORT``, one CRTP packet per datagram, byte 0 the header: the
wire format of cflib's UDP driver and of Bitcraze's software-in-the-loop firmware). One thread
receives from every socket and lets each drone's :class:`DroneFirmware` answer; one thread steps
one :class:`QuadrotorSimulator` for all drones in real time at ``vehicle.physics_rate_hz``
(catching up in chunks when late, cut at the next log period so every log sample is taken on
time), turning each firmware's mode into the simulator's setpoint row and sending the log blocks
that are due. Faults (:class:`EmulatorFaults`) sit between the sockets and the firmware.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import random
import selectors
import socket
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, DeviceError, InputDataError
from swarmpaint.vehicles.backend import VehicleState
from swarmpaint.vehicles.clock import WallClock
from swarmpaint.vehicles.emulator.crtp import (
    NULL_CHANNEL,
    PORT_LINK,
    PORT_LOG,
    Reply,
    header,
    is_streamed,
    split_header,
)
from swarmpaint.vehicles.emulator.firmware import DEFAULT_BATTERY_V, DroneFirmware, DroneStats
from swarmpaint.vehicles.simulator import QuadrotorSimulator

log = logging.getLogger(__name__)

DEFAULT_BASE_PORT = 19850
"""First port of cflib's UDP scan (it probes 19850-19859)."""
_MAX_CHUNK_STEPS = 20
_CONTROL_PERIOD_S = 0.005
"""The firmware ticks at most this often (200 Hz): a faster physics rate steps in chunks."""
_RECEIVE_POLL_S = 0.1
_MAX_DATAGRAM_BYTES = 64


@dataclass(frozen=True)
class EmulatorFaults:
    """Faults injected between the UDP sockets and the emulated firmware (all off by default)."""

    packet_loss: float = 0.0
    """Probability [0, 1) that a streamed datagram, in or out, is dropped (seeded). Streamed:
    setpoints, external positions, pings, log data; requests cflib waits for and one-shot commands
    are never dropped (cflib's UDP driver never resends, a radio link retransmits them)."""
    latency_s: float = 0.0
    """Extra delay [s] on every reply and log packet."""
    drop_link: Mapping[int, float] = field(default_factory=dict)
    """Drone index -> seconds after that drone's motors first start: its link goes silent for good."""
    battery_drain_v_per_s: float = 0.0
    """Battery voltage lost per second while the motors run [V/s]."""
    battery_start_v: Mapping[int, float] = field(default_factory=dict)
    """Drone index -> battery voltage at start [V] (others start at 4.15 V)."""
    seed: int = 0
    """Seed of the packet loss (one stream per drone and direction) and of the simulator's gusts
    (the same gusts as the plain simulator run with this seed)."""

    def check(self, n_drones: int) -> None:
        """Raise ConfigError naming the first value out of range for ``n_drones`` drones."""
        if not 0.0 <= self.packet_loss < 1.0:
            raise ConfigError(f"packet_loss must be in [0, 1), got {self.packet_loss}")
        if not (math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 10.0):
            raise ConfigError(f"latency_s must be in [0, 10] s, got {self.latency_s}")
        if not (math.isfinite(self.battery_drain_v_per_s) and self.battery_drain_v_per_s >= 0):
            raise ConfigError(
                f"battery_drain_v_per_s must be >= 0 V/s, got {self.battery_drain_v_per_s}"
            )
        for name, table, lo, hi in (
            ("drop_link", self.drop_link, 0.0, math.inf),
            ("battery_start_v", self.battery_start_v, 2.5, 4.5),
        ):
            for index, value in table.items():
                if not 0 <= index < n_drones:
                    raise ConfigError(
                        f"{name} names drone {index}, but drones are numbered 0 to {n_drones - 1}"
                    )
                if not (math.isfinite(value) and lo <= value <= hi):
                    raise ConfigError(f"{name}[{index}] = {value} is outside [{lo}, {hi}]")


class CrazyflieEmulator:
    """``n_drones`` emulated Crazyflies, each a UDP port that cflib connects to as ``udp://HOST:PORT``.

    ``base_port`` 0 lets the OS choose free ports (tests); otherwise drone ``i`` listens on
    ``base_port + i``. ``start_positions_m`` ``(n, 3)`` defaults to the simulator's floor grid,
    so a mission starts as on the plain simulator. Sockets and threads open in :meth:`open` (or
    ``with``); :meth:`close` stops them (idempotent). Threads are daemon threads.
    """

    def __init__(
        self,
        n_drones: int,
        cfg: Config,
        host: str = "127.0.0.1",
        base_port: int = DEFAULT_BASE_PORT,
        faults: EmulatorFaults | None = None,
        start_positions_m: npt.ArrayLike | None = None,
    ) -> None:
        self._n = n_drones
        self._cfg = cfg
        self._host = host
        self._base_port = base_port
        self._faults = faults if faults is not None else EmulatorFaults()
        self._start = start_positions_m
        self._clock = WallClock()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._sockets: list[socket.socket] = []
        self._firmware: list[DroneFirmware] = []
        self._peers: list[tuple[str, int] | None] = []
        self._rng_in: list[random.Random] = []
        self._rng_out: list[random.Random] = []
        self._sim: QuadrotorSimulator | None = None
        self._outbox: list[tuple[float, int, int, bytes, tuple[str, int]]] = []
        self._outbox_ready = threading.Condition()
        self._sequence = itertools.count()

    def open(self) -> None:
        """Start the physics, bind one socket per drone and start the threads."""
        if self._sim is not None:
            return
        if self._n < 1:
            raise ConfigError(f"the emulator needs at least one drone, got {self._n}")
        if not 0 <= self._base_port <= 65535 - self._n:
            raise ConfigError(f"base port {self._base_port} leaves no room for {self._n} drones")
        self._faults.check(self._n)
        sim = QuadrotorSimulator(
            self._n, self._cfg.vehicle, self._cfg.zone, self._start, seed=self._faults.seed
        )
        sim.open()
        self._firmware = self._make_firmware(sim.state().positions_m)
        self._rng_in = [random.Random(f"{self._faults.seed}:{i}:in") for i in range(self._n)]
        self._rng_out = [random.Random(f"{self._faults.seed}:{i}:out") for i in range(self._n)]
        self._peers = [None] * self._n
        self._sockets = self._bind()
        self._sim = sim
        self._stop.clear()
        self._clock = WallClock()
        self._clock.now_s()
        self._start_thread(self._receive_loop, "emulator-receive")
        self._start_thread(self._physics_loop, "emulator-physics")
        if self._faults.latency_s > 0:
            self._start_thread(self._send_loop, "emulator-send")
        log.info("Crazyflie emulator: %d drones on %s", self._n, ", ".join(self.uris))

    def _make_firmware(self, start_positions_m: npt.NDArray[np.float64]) -> list[DroneFirmware]:
        faults = self._faults
        return [
            DroneFirmware(
                i,
                start_positions_m[i],
                faults.battery_start_v.get(i, DEFAULT_BATTERY_V),
                faults.battery_drain_v_per_s,
            )
            for i in range(self._n)
        ]

    def close(self) -> None:
        """Stop every thread, close every socket and the simulator; safe to call twice."""
        self._stop.set()
        with self._outbox_ready:
            self._outbox_ready.notify_all()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads = []
        for sock in self._sockets:
            sock.close()
        self._sockets = []
        if self._sim is not None:
            self._sim.close()
            self._sim = None

    def __enter__(self) -> CrazyflieEmulator:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run_forever(self) -> None:
        """Block until :meth:`close` is called from another thread (or Ctrl-C raises in the caller)."""
        self._check_open()
        while not self._stop.wait(0.5):
            pass

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return self._n

    @property
    def ports(self) -> list[int]:
        """The UDP port of each drone (after :meth:`open`)."""
        return [sock.getsockname()[1] for sock in self._sockets]

    @property
    def uris(self) -> list[str]:
        """cflib URIs, ``udp://HOST:PORT``, one per drone (after :meth:`open`)."""
        return [f"udp://{self._host}:{port}" for port in self.ports]

    def true_state(self) -> VehicleState:
        """The physics' exact state of every drone (the truth the estimates report)."""
        sim = self._check_open()
        with self._lock:
            return sim.state()

    def stats(self, index: int) -> DroneStats:
        """Counters and state of drone ``index``."""
        self._check_open()
        if not 0 <= index < self._n:
            raise InputDataError(f"drone index {index} out of range: drones are 0 to {self._n - 1}")
        with self._lock:
            return self._firmware[index].stats()

    def _check_open(self) -> QuadrotorSimulator:
        if self._sim is None:
            raise DeviceError("the emulator is not open: call open() or use it in a with block")
        return self._sim

    def _bind(self) -> list[socket.socket]:
        sockets: list[socket.socket] = []
        for i in range(self._n):
            port = 0 if self._base_port == 0 else self._base_port + i
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind((self._host, port))
            except OSError as exc:
                sock.close()
                for opened in sockets:
                    opened.close()
                raise DeviceError(
                    f"cannot listen on UDP {self._host}:{port} ({exc.strerror or exc}): another "
                    "emulator or Crazyflie simulation may be using it; choose another --port"
                ) from exc
            sock.setblocking(False)
            sockets.append(sock)
        return sockets

    def _start_thread(self, target: object, name: str) -> None:
        thread = threading.Thread(target=self._guarded, args=(target,), name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _guarded(self, target: object) -> None:
        try:
            target()  # type: ignore[operator]
        except Exception:
            if not self._stop.is_set():
                log.exception(
                    "Crazyflie emulator thread failed; the emulated drones stop answering"
                )

    def _receive_loop(self) -> None:
        selector = selectors.DefaultSelector()
        for i, sock in enumerate(self._sockets):
            selector.register(sock, selectors.EVENT_READ, i)
        with selector:
            while not self._stop.is_set():
                for key, _ in selector.select(_RECEIVE_POLL_S):
                    self._drain(key.fileobj, key.data)  # type: ignore[arg-type]

    def _drain(self, sock: socket.socket, index: int) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(_MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                log.debug("drone %d: receive error %s", index, exc)
                return
            if data:
                self._on_datagram(index, data, addr)

    def _on_datagram(self, index: int, data: bytes, addr: tuple[str, int]) -> None:
        port, channel = split_header(data[0])
        payload = data[1:]
        now_s = self._clock.now_s()
        with self._lock:
            firmware = self._firmware[index]
            if not self._link_alive(firmware, now_s):
                return
            if self._lost(self._rng_in[index], port, channel, payload):
                firmware.counters.dropped_in += 1
                return
            firmware.counters.packets_in += 1
            if not (port == PORT_LINK and channel == NULL_CHANNEL):
                self._peers[index] = addr
            datagrams = self._outgoing(firmware, firmware.handle(port, channel, payload, now_s))
        self._send(index, datagrams, addr, now_s)

    def _lost(self, rng: random.Random, port: int, channel: int, payload: bytes) -> bool:
        loss = self._faults.packet_loss
        return loss > 0 and is_streamed(port, channel, payload) and rng.random() < loss

    def _link_alive(self, firmware: DroneFirmware, now_s: float) -> bool:
        """False once the drone's drop_link time has passed (it then stays silent)."""
        if firmware.link_up:
            after_s = self._faults.drop_link.get(firmware.index)
            started_s = firmware.motors_started_s
            if after_s is not None and started_s is not None and now_s >= started_s + after_s:
                firmware.link_up = False
                log.info("drone %d: link dropped (fault injection)", firmware.index)
        return firmware.link_up

    def _outgoing(self, firmware: DroneFirmware, replies: list[Reply]) -> list[bytes]:
        """Datagrams of ``replies`` that survive the packet loss; counts both kinds."""
        datagrams = []
        for port, channel, payload in replies:
            if self._lost(self._rng_out[firmware.index], port, channel, payload):
                firmware.counters.dropped_out += 1
                continue
            firmware.counters.packets_out += 1
            datagrams.append(bytes([header(port, channel)]) + payload)
        return datagrams

    def _send(
        self, index: int, datagrams: list[bytes], addr: tuple[str, int], now_s: float
    ) -> None:
        if not datagrams:
            return
        if self._faults.latency_s > 0:
            with self._outbox_ready:
                for datagram in datagrams:
                    due_s = now_s + self._faults.latency_s
                    heapq.heappush(
                        self._outbox, (due_s, next(self._sequence), index, datagram, addr)
                    )
                self._outbox_ready.notify()
            return
        for datagram in datagrams:
            self._send_now(index, datagram, addr)

    def _send_now(self, index: int, datagram: bytes, addr: tuple[str, int]) -> None:
        try:
            self._sockets[index].sendto(datagram, addr)
        except OSError as exc:
            log.debug("drone %d: send error %s", index, exc)

    def _send_loop(self) -> None:
        """Send delayed datagrams when their time comes (latency fault)."""
        with self._outbox_ready:
            while not self._stop.is_set():
                if not self._outbox:
                    self._outbox_ready.wait(_RECEIVE_POLL_S)
                    continue
                wait_s = self._outbox[0][0] - self._clock.now_s()
                if wait_s > 0:
                    self._outbox_ready.wait(wait_s)
                    continue
                _, _, index, datagram, addr = heapq.heappop(self._outbox)
                self._send_now(index, datagram, addr)

    def _physics_loop(self) -> None:
        sim = self._check_open()
        dt_s = sim.dt_s
        while not self._stop.is_set():
            lag_steps = int((self._clock.now_s() - sim.time_s) / dt_s)
            with self._lock:
                steps = self._chunk_steps(sim.time_s, dt_s, lag_steps)
                self._control(sim, steps * dt_s)
                sim.advance(steps * dt_s)
            self._clock.wait_until(sim.time_s)

    def _chunk_steps(self, now_s: float, dt_s: float, lag_steps: int) -> int:
        """Steps to take now: the lag (at least one control period, at most a chunk), cut at the
        next log period so that every log sample is taken at its time."""
        min_steps = max(1, round(_CONTROL_PERIOD_S / dt_s))
        steps = max(min_steps, min(_MAX_CHUNK_STEPS, lag_steps))
        next_due_s = min(firmware.next_log_due_s() for firmware in self._firmware)
        if math.isfinite(next_due_s):
            steps = max(1, min(steps, math.ceil((next_due_s - now_s) / dt_s - 1e-6)))
        return steps

    def _control(self, sim: QuadrotorSimulator, chunk_s: float) -> None:
        """Hand every firmware the state, send the log blocks now due, set the simulator's targets."""
        state = sim.state()
        now_s = state.time_s
        attitude = sim.attitude_rad
        n = self._n
        positions, velocities = np.empty((n, 3)), np.empty((n, 3))
        active = np.zeros(n, dtype=bool)
        for i, firmware in enumerate(self._firmware):
            positions[i], velocities[i], active[i] = firmware.tick(
                now_s,
                chunk_s,
                state.positions_m[i],
                state.velocities_mps[i],
                attitude[i],
                bool(state.airborne[i]),
            )
            self._send_logs(firmware, now_s)
        sim.send_setpoints(positions, velocities, active)

    def _send_logs(self, firmware: DroneFirmware, now_s: float) -> None:
        payloads = firmware.log_packets(now_s)
        peer = self._peers[firmware.index]
        if not self._link_alive(firmware, now_s) or not payloads or peer is None:
            return
        replies = [(PORT_LOG, 2, payload) for payload in payloads]
        self._send(firmware.index, self._outgoing(firmware, replies), peer, now_s)
