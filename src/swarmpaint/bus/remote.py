"""The fleet of a flight process, seen from an operator process: the same calls as :class:`Fleet`.

:class:`RemoteFleet` is what the operator session and the run loop fly when ``bus.operator`` names
this process: each fleet call is a Zenoh query to the flight process (:mod:`.flight`), refused
calls raise :class:`FlightError` with the flight's reason, and :meth:`RemoteFleet.step` says the
operator is still there, waits one control tick and returns the newest fleet state the flight
published. Fleet states out of order are dropped.
"""

from __future__ import annotations

import json
import logging
import secrets
import threading
import time
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.bus import fleet_codec
from swarmpaint.bus.zenoh_session import (
    check_name,
    command_key,
    fleet_state_key,
    heartbeat_key,
    open_session,
    operator_token_key,
)
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError, FlightError, InputDataError
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.clock import Clock, TickPacer, WallClock

log = logging.getLogger(__name__)

_AIRBORNE_PHASES = (
    FleetPhase.TAKING_OFF,
    FleetPhase.HOVERING,
    FleetPhase.FOLLOWING_PATH,
    FleetPhase.FORMATION,
)
ANSWER_TIMEOUT_S = 6.0
"""Longest wait for the flight process to answer a command [s]."""
LINK_WARNING_S = 1.0
"""No fleet state this long: the operator screen says the flight process is silent [s]."""


class RemoteFleet:
    """The fleet served on ``cfg.bus`` by a flight process, for the operator ``cfg.bus.operator``."""

    def __init__(self, cfg: Config, clock: Clock | None = None) -> None:
        self._cfg = cfg
        self._swarm = check_name(cfg.bus.swarm, "bus.swarm")
        self._name = check_name(cfg.bus.operator or "operator", "bus.operator")
        self._clock: Clock = clock if clock is not None else WallClock()
        self._lock = threading.Condition()
        self._state: FleetState | None = None
        self._info: dict[str, Any] = {}
        self._seq_seen = 0
        self._state_s = -float("inf")
        """When the newest fleet state came (monotonic s)."""
        self._path: TimedPath | None = None
        self._path_version = -1
        self._seq = 0
        self._instance = secrets.token_hex(8)
        """This process's commands are numbered apart from an earlier one's of the same name."""
        self._session: Any = None
        self._handles: list[Any] = []
        self._pacer = TickPacer(self._clock)
        self.dropped = 0
        """Fleet states dropped (malformed or out of order)."""
        self.applied_s = float("nan")
        """The flight process's monotonic clock when it ran the last accepted command [s]: its
        setpoints to the nodes stamped later reflect that command."""

    # the fleet API --------------------------------------------------------------------------

    def open(self) -> None:
        """Join the bus and wait for the flight process's first fleet state."""
        bus = self._cfg.bus
        self._session = open_session(bus, listen=False)
        self._handles = [
            self._session.declare_subscriber(fleet_state_key(self._swarm), self._on_state),
            self._session.liveliness().declare_token(operator_token_key(self._swarm, self._name)),
        ]
        with self._lock:
            found = self._lock.wait_for(lambda: self._state is not None, bus.discover_timeout_s)
        if not found:
            self.close()
            raise DeviceError(
                f"no flight process answers for swarm {self._swarm!r} on {bus.endpoint} within "
                f"{bus.discover_timeout_s:g} s: start `swarmpaint flight` (same --endpoint, --swarm)"
            )
        self._pacer.restart()

    def close(self, land: bool = True) -> None:
        """Leave the bus; an airborne swarm is asked to land first (unless ``land`` is False: a
        start-up check leaves the swarm as it found it)."""
        if self._session is None:
            return
        try:
            if land and self._state is not None and self._state.phase in _AIRBORNE_PHASES:
                self.land()
        except (FlightError, DeviceError) as exc:
            log.warning("landing on leaving the bus was refused: %s", exc)
        finally:
            for handle in self._handles:
                handle.undeclare()
            self._handles = []
            self._session.close()
            self._session = None

    def __enter__(self) -> RemoteFleet:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def state(self) -> FleetState:
        """The newest fleet state the flight process published."""
        with self._lock:
            assert self._state is not None, "open() first"
            return self._state

    @property
    def phase(self) -> FleetPhase:
        """The fleet's phase now."""
        return self.state.phase

    @property
    def is_idle(self) -> bool:
        """The flight's fleet has finished its command (as of its newest state)."""
        with self._lock:
            return bool(self._info.get("is_idle", False))

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return self.state.n_drones

    def step(self, dt_s: float) -> FleetState:
        """Say the operator is here, wait one tick, return the newest fleet state."""
        self._session.put(heartbeat_key(self._swarm), self._name.encode("utf-8"))
        self._pacer.wait(dt_s)
        return self.state

    def take_off(self, height_m: float | None = None) -> None:
        """Take off (see :meth:`Fleet.take_off`)."""
        self._call("take_off", height_m=height_m)

    def land(self) -> None:
        """Land every drone."""
        self._call("land")

    def hover(self) -> None:
        """Hold every drone where it is."""
        self._call("hover")

    def emergency_land(self) -> None:
        """Descend every airborne drone now."""
        self._call("emergency_land")

    def follow_path(
        self,
        path: TimedPath,
        shape: Any = "line",
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
    ) -> None:
        """Fly ``path`` as a formation."""
        self._call(
            "follow_path",
            path=fleet_codec.path_json(path),
            shape=None if shape is None else str(shape),
            spacing_m=spacing_m,
            rotation_rad=rotation_rad,
        )

    def go_to_formation(
        self,
        shape: Any,
        center_m: npt.ArrayLike,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
    ) -> None:
        """Fly into a formation."""
        self._call(
            "go_to_formation",
            shape=fleet_codec.layout_json(shape),
            center_m=np.asarray(center_m, dtype=float).tolist(),
            spacing_m=spacing_m,
            rotation_rad=rotation_rad,
        )

    def set_formation_pose(
        self,
        center_m: npt.ArrayLike,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
        shape: Any = None,
    ) -> None:
        """Move, spread and turn the current formation."""
        self._call(
            "set_formation_pose",
            center_m=np.asarray(center_m, dtype=float).tolist(),
            spacing_m=spacing_m,
            rotation_rad=rotation_rad,
            shape=fleet_codec.layout_json(shape),
        )

    @property
    def link_warning(self) -> str | None:
        """A line for the operator screen while the flight process sends no fleet state."""
        with self._lock:
            silent = self._silent_for(LINK_WARNING_S)
            age_s = time.monotonic() - self._state_s
        if not silent:
            return None
        return (
            f"flight process silent for {age_s:.0f} s: each node holds its drones, then lands "
            "them; the screen shows the last state it sent"
        )

    def _silent_for(self, limit_s: float) -> bool:
        """No fleet state for longer than ``limit_s`` (lock held)."""
        return self._state is not None and time.monotonic() - self._state_s > limit_s

    # the bus --------------------------------------------------------------------------------

    def _call(self, name: str, **args: Any) -> None:
        silent = self.link_warning
        if silent is not None:  # refused at once: waiting for an answer would stall the loop
            raise FlightError(silent)
        self._seq += 1
        payload = fleet_codec.encode_command(
            self._name, self._seq, name, args, self._cfg.bus.takeover, self._instance
        )
        replies = self._session.get(
            command_key(self._swarm), payload=payload, timeout=ANSWER_TIMEOUT_S
        )
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                answer = json.loads(reply.ok.payload.to_bytes().decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError):
                continue
            if answer.get("ok"):
                applied = answer.get("applied_s")
                self.applied_s = float(applied) if isinstance(applied, int | float) else np.nan
                return
            raise FlightError(str(answer.get("error", "refused by the flight process")))
        raise FlightError(
            f"the flight process did not answer {name} within {ANSWER_TIMEOUT_S:g} s (is it "
            "running?); without it, each node holds its drones, then lands them"
        )

    def _on_state(self, sample: Any) -> None:
        try:
            seq, state, info = fleet_codec.decode_fleet_state(sample.payload.to_bytes())
            path = fleet_codec.path_from_json(info["path"]) if "path" in info else None
        except InputDataError as exc:
            self.dropped += 1
            log.debug("dropped a fleet state: %s", exc)
            return
        with self._lock:
            if seq <= self._seq_seen and not self._silent_for(LINK_WARNING_S):
                self.dropped += 1
                return
            self._seq_seen = seq  # a flight process started again numbers from 1: followed
            self._state_s = time.monotonic()
            if "path" in info:
                self._path, self._path_version = path, int(info["path_version"])
            elif int(info["path_version"]) != self._path_version:
                self._path = None  # changed, and this message does not carry it yet
            self._state = _with_path(state, self._path)
            self._info = info
            self._lock.notify_all()


def _with_path(state: FleetState, path: TimedPath | None) -> FleetState:
    return replace(state, path=path)
