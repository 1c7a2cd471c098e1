"""The drones of every node on the bus as one :class:`~swarmpaint.vehicles.backend.VehicleBackend`.

The flight process (``--backend bus``) listens on ``bus.endpoint``; nodes connect and declare
liveliness tokens naming their drones. :meth:`BusBackend.open` waits until the tokens cover drones
0 .. ``swarm.n_drones`` - 1, each exactly once, and every node has sent its state. Then each tick
sends every node its slice of the setpoints and assembles the swarm's state from the nodes' latest
messages. A node whose token goes away, or that is silent for ``bus.node_timeout_s``, has lost its
drones: they are reported ``withdrawn`` at their last positions, and the fleet keeps clear of them
(``swarm.on_drone_lost``). State messages out of order are dropped. A node that joins after
:meth:`BusBackend.open` is ignored with a warning: every drone is flown by then, so it could
only serve drones another node flies.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmpaint.bus import messages
from swarmpaint.bus.zenoh_session import (
    check_name,
    flight_token_key,
    node_tokens,
    open_session,
    parse_node_token,
    setpoints_key,
    state_key,
    stop_key,
)
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleState, check_setpoints
from swarmpaint.vehicles.clock import Clock, TickPacer, WallClock

log = logging.getLogger(__name__)


@dataclass
class _NodeView:
    """What the flight process knows of one node."""

    offset: int
    count: int
    instance: str
    """The node process's random id; another id under the same name is a second process."""
    alive: bool = True
    twice: bool = False
    """A second process runs under this name (both would fly the same drones)."""
    seq: int = 0
    received_s: float = -np.inf
    problems: tuple[str, ...] = ()


class BusBackend:
    """``cfg.swarm.n_drones`` drones served by node processes (module docstring)."""

    def __init__(
        self,
        cfg: Config,
        clock: Clock | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self._cfg = cfg
        self._swarm = check_name(cfg.bus.swarm, "bus.swarm")
        self._clock: Clock = clock if clock is not None else WallClock()
        self._monotonic = monotonic
        n = cfg.swarm.n_drones
        self._n = n
        self._lock = threading.Condition()
        self._p = np.zeros((n, 3))
        self._v = np.zeros((n, 3))
        self._airborne = np.zeros(n, dtype=bool)
        self._withdrawn = np.zeros(n, dtype=bool)
        self._lost = np.zeros(n, dtype=bool)
        self._nodes: dict[str, _NodeView] = {}
        self._session: Any = None
        self._handles: list[Any] = []
        self._publishers: dict[str, Any] = {}
        self._seq = 0
        self._pacer = TickPacer(self._clock)
        self.dropped = 0
        """State messages dropped (malformed or out of order)."""
        self.received = 0
        """State messages applied."""
        self.received_bytes = 0
        """Bytes of the state messages applied."""
        self.refused: list[str] = []
        """Nodes that joined after :meth:`open` (their drones are already flown): ignored."""
        self._formed = False

    @property
    def n_drones(self) -> int:
        """Number of drones in the swarm (over every node)."""
        return self._n

    @property
    def is_simulated(self) -> bool:
        """False: the nodes may fly real drones."""
        return False

    @property
    def session(self) -> Any:
        """The Zenoh session listening on ``bus.endpoint`` (after :meth:`open`), which the flight
        process also serves its operators on."""
        return self._session

    @property
    def nodes(self) -> dict[str, tuple[int, int, bool]]:
        """Each node's (offset, count, alive)."""
        with self._lock:
            return {k: (v.offset, v.count, v.alive) for k, v in self._nodes.items()}

    def open(self) -> None:
        """Listen on the bus and wait for nodes covering every drone; DeviceError naming the
        drones no node serves (or served twice) after ``bus.discover_timeout_s``."""
        bus = self._cfg.bus
        self._session = open_session(bus, listen=True)
        try:
            liveliness = self._session.liveliness()
            self._handles = [
                liveliness.declare_token(flight_token_key(self._swarm)),
                liveliness.declare_subscriber(
                    node_tokens(self._swarm), self._on_token, history=True
                ),
            ]
            with self._lock:
                ready = self._lock.wait_for(self._covered, bus.discover_timeout_s)
                problem = None if ready else self._coverage_problem()
            if problem is not None:
                raise DeviceError(
                    f"the nodes on {bus.endpoint} do not serve the swarm {self._swarm!r} of "
                    f"{self._n} drones after {bus.discover_timeout_s:g} s: {problem}; start "
                    "`swarmpaint node` processes for every drone (--offset, --drones)"
                )
        except BaseException:
            self.close()
            raise
        with self._lock:
            self._formed = True
        self._pacer.restart()

    def problems(self) -> list[str]:
        """The nodes' own pre-flight problems, and nodes that stopped answering."""
        with self._lock:
            self._update_lost()
            lines = [
                f"node {name}: {p}" for name, view in self._nodes.items() for p in view.problems
            ]
            lines += [
                f"node {name} (drones {v.offset}-{v.offset + v.count - 1}) is not answering"
                for name, v in self._nodes.items()
                if not v.alive
            ]
            return lines

    def state(self) -> VehicleState:
        """The nodes' latest states, drones of lost nodes withdrawn at their last positions."""
        with self._lock:
            self._update_lost()
            withdrawn = self._withdrawn | self._lost
            return VehicleState(
                time_s=self._clock.now_s(),
                positions_m=self._p.copy(),
                velocities_mps=np.where(self._lost[:, None], 0.0, self._v),
                airborne=self._airborne & ~self._lost,
                withdrawn=withdrawn if withdrawn.any() else None,
            )

    def send_setpoints(
        self, positions_m: FloatArray, velocities_mps: FloatArray, active: BoolArray
    ) -> None:
        """Each live node its slice, in one message."""
        p, v, a = check_setpoints(self._n, positions_m, velocities_mps, active)
        self._seq += 1
        with self._lock:
            live = [(k, n.offset, n.count) for k, n in self._nodes.items() if n.alive]
        for name, offset, count in live:
            end = offset + count
            msg = messages.Setpoints(
                self._seq, self._monotonic(), offset, p[offset:end], v[offset:end], a[offset:end]
            )
            self._publisher(name).put(messages.encode_setpoints(msg))

    def advance(self, dt_s: float) -> None:
        """Wait for the next control tick (never bursts to catch up)."""
        self._pacer.wait(dt_s)

    def stop_motors(self) -> None:
        """Every node cuts its motors now."""
        self._seq += 1
        if self._session is not None:
            self._session.put(stop_key(self._swarm), messages.encode_stop(self._seq, 0.0))

    def close(self) -> None:
        """Leave the bus (nodes then hover their drones, and land them after a while)."""
        for handle in self._handles + list(self._publishers.values()):
            handle.undeclare()
        self._handles, self._publishers = [], {}
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> BusBackend:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _publisher(self, node: str) -> Any:
        if node not in self._publishers:
            self._publishers[node] = self._session.declare_publisher(
                setpoints_key(self._swarm, node)
            )
        return self._publishers[node]

    def _on_token(self, sample: Any) -> None:
        import zenoh

        parsed = parse_node_token(str(sample.key_expr))
        if parsed is None:
            return
        name, offset, count, instance = parsed
        with self._lock:
            view = self._nodes.get(name)
            if sample.kind == zenoh.SampleKind.DELETE:
                if view is not None and view.instance != instance and not self._formed:
                    view.twice = False  # the second process left before take-off
                elif view is not None and view.alive:
                    log.warning("node %s left the bus: its drones are lost", name)
                    view.alive = False
            elif view is not None and view.instance != instance and not view.twice:
                view.twice = True  # before take-off: refused (_coverage_problem)
                if self._formed:  # in flight: no setpoints to either, so both hover, then land
                    log.error(
                        "two node processes are named %s: its drones are lost; give every node "
                        "its own --name",
                        name,
                    )
                    view.alive = False
            elif name not in self._nodes and self._formed:
                if name not in self.refused:  # a typo in --offset, a spare radio: never let it
                    self.refused.append(name)  # take over, or count as lost, flying drones
                    log.warning(
                        "node %s (drones %d-%d) joined a swarm already formed: ignored, stop it",
                        name,
                        offset,
                        offset + count - 1,
                    )
            elif name not in self._nodes:
                self._nodes[name] = _NodeView(offset, count, instance)
                self._handles.append(
                    self._session.declare_subscriber(
                        state_key(self._swarm, name),
                        lambda s, node=name: self._on_state(node, s.payload.to_bytes()),
                    )
                )
            self._lock.notify_all()

    def _on_state(self, node: str, payload: bytes) -> None:
        try:
            msg = messages.decode_state(payload)
        except InputDataError as exc:
            self.dropped += 1
            log.debug("dropped a state message from %s: %s", node, exc)
            return
        with self._lock:
            view = self._nodes.get(node)
            count = msg.positions_m.shape[0]
            if (
                view is None
                or msg.seq <= view.seq
                or (msg.offset, count) != (view.offset, view.count)
            ):
                self.dropped += 1
                return
            if view.offset + count > self._n:
                return
            view.seq, view.received_s, view.problems = (
                msg.seq,
                self._monotonic(),
                tuple(msg.problems),
            )
            self.received += 1
            self.received_bytes += len(payload)
            rows = slice(view.offset, view.offset + count)
            self._p[rows], self._v[rows] = msg.positions_m, msg.velocities_mps
            self._airborne[rows], self._withdrawn[rows] = msg.airborne, msg.withdrawn
            self._lock.notify_all()

    def _covered(self) -> bool:
        return self._coverage_problem() is None

    def _coverage_problem(self) -> str | None:
        """What is wrong with the live nodes' drone ranges, or None when they cover the swarm
        exactly and each has sent state."""
        served = np.zeros(self._n, dtype=int)
        for view in self._nodes.values():
            if view.alive:
                served[view.offset : min(self._n, view.offset + view.count)] += 1
        missing = np.flatnonzero(served == 0)
        twice = np.flatnonzero(served > 1)
        beyond = [k for k, v in self._nodes.items() if v.offset + v.count > self._n]
        silent = [k for k, v in self._nodes.items() if v.alive and np.isinf(v.received_s)]
        twice_named = [k for k, v in self._nodes.items() if v.twice]
        if twice_named:
            return f"two node processes are named {', '.join(twice_named)}"
        if missing.size:
            return f"no node serves drone(s) {_ranges(missing)}"
        if twice.size:
            return f"drone(s) {_ranges(twice)} are served by two nodes"
        if beyond:
            return f"node(s) {', '.join(beyond)} serve drones beyond swarm.n_drones = {self._n}"
        if silent:
            return f"node(s) {', '.join(silent)} have sent no state yet"
        return None

    def _update_lost(self) -> None:
        """Mark the drones of nodes gone or silent for ``bus.node_timeout_s`` lost (lock held)."""
        now_s = self._monotonic()
        for name, view in self._nodes.items():
            silent = now_s - view.received_s > self._cfg.bus.node_timeout_s
            if view.alive and silent:
                log.warning(
                    "node %s silent for %.2f s: its drones are lost", name, now_s - view.received_s
                )
                view.alive = False
            if not view.alive:
                self._lost[view.offset : view.offset + view.count] = True


def _ranges(indices: np.ndarray) -> str:
    """``[0, 1, 2, 5]`` as ``0-2, 5``."""
    values = [int(x) for x in indices]
    breaks = [k for k in range(1, len(values)) if values[k] != values[k - 1] + 1]
    runs = zip([0, *breaks], [*breaks, len(values)], strict=True)
    return ", ".join(
        f"{values[a]}-{values[b - 1]}" if b - a > 1 else f"{values[a]}" for a, b in runs
    )
