"""The flight process: one fleet, commanded by an operator over the bus, its state published each tick.

``swarmpaint flight`` owns the :class:`~swarmpaint.swarm.fleet.Fleet` (over the simulator, the
nodes on the bus, or Crazyflies) and steps it at ``swarm.control_rate_hz``. Operators send fleet
calls as Zenoh queries (:mod:`.fleet_codec`); each is run between two ticks and answered accepted
(with ``applied_s``, this process's monotonic clock when it ran: setpoints stamped later reflect it),
or refused with the reason, as the session sees in one process. Rules:

- the first operator to command the swarm flies it; another is refused unless it asks to take
  over (``--takeover``);
- commands from one operator process whose sequence number does not grow are late: refused, not
  applied; an emergency landing is taken from any operator;
- when the operator flying the swarm is silent for ``bus.operator_timeout_s`` (its process died,
  or its link stalls) the swarm hovers, and a new command (or a take-over) resumes control; when
  no command comes for ``bus.operator_land_after_s`` more, the swarm lands, as a lost hand lands
  it in one process.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmpaint.bus import fleet_codec
from swarmpaint.bus.zenoh_session import (
    check_name,
    command_key,
    fleet_state_key,
    flight_token_key,
    heartbeat_key,
    open_session,
    operator_tokens,
)
from swarmpaint.config import Config
from swarmpaint.errors import InputDataError, SwarmPaintError
from swarmpaint.swarm.fleet import Fleet, FleetPhase

log = logging.getLogger(__name__)

FLYING = (
    FleetPhase.TAKING_OFF,
    FleetPhase.FOLLOWING_PATH,
    FleetPhase.FORMATION,
    FleetPhase.HOVERING,
)
PATH_EVERY_TICKS = 50
"""The current path rides along with the fleet state at least this often (once a second)."""
ANSWER_TIMEOUT_S = 5.0


@dataclass
class _Job:
    command: dict[str, Any]
    done: threading.Event = field(default_factory=threading.Event)
    error: str | None = None
    applied_s: float = float("nan")
    """The flight's monotonic clock when the command ran (setpoints stamped later reflect it)."""


class FlightServer:
    """Serves ``fleet`` (opened by the caller) to operators on ``cfg.bus``."""

    def __init__(
        self,
        cfg: Config,
        fleet: Fleet,
        session: Any = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self._cfg = cfg
        self._fleet = fleet
        self._swarm = check_name(cfg.bus.swarm, "bus.swarm")
        self._session = session
        self._own_session = session is None
        self._monotonic = monotonic
        self._jobs: queue.Queue[_Job] = queue.Queue()
        self._lock = threading.Lock()
        self._owner: str | None = None
        self._last_seq: dict[tuple[str, str], int] = {}
        self._heard_s = -np.inf
        self._held_since_s: float | None = None
        """When the swarm was held for a silent operator (monotonic s), or None."""
        self._landed = False
        self._seq = 0
        self._path_version = 0
        self._path: object = None

    @property
    def owner(self) -> str | None:
        """The operator flying the swarm now."""
        with self._lock:
            return self._owner

    def run(self, stop: threading.Event) -> None:
        """Step the fleet and serve commands until ``stop`` is set."""
        if self._own_session:
            self._session = open_session(self._cfg.bus, listen=True)
        handles = [
            self._session.declare_queryable(command_key(self._swarm), self._on_query),
            self._session.declare_subscriber(heartbeat_key(self._swarm), self._on_heartbeat),
            self._session.liveliness().declare_subscriber(
                operator_tokens(self._swarm), self._on_operator_token
            ),
        ]
        if self._own_session:
            handles.append(self._session.liveliness().declare_token(flight_token_key(self._swarm)))
        publisher = self._session.declare_publisher(fleet_state_key(self._swarm))
        dt_s = 1.0 / self._cfg.swarm.control_rate_hz
        try:
            while not stop.is_set():
                self._run_jobs()
                self._watch_operator()
                state = self._fleet.step(dt_s)
                self._publish(publisher, state)
        finally:
            for handle in handles:
                handle.undeclare()
            publisher.undeclare()
            self._refuse_waiting("the flight process is stopping")
            if self._own_session:
                self._session.close()

    def _publish(self, publisher: Any, state: Any) -> None:
        if state.path is not self._path:
            self._path, self._path_version = state.path, self._path_version + 1
            with_path = True
        else:
            with_path = self._seq % PATH_EVERY_TICKS == 0
        self._seq += 1
        publisher.put(
            fleet_codec.encode_fleet_state(
                state,
                self._seq,
                self._monotonic(),
                self._fleet.is_idle,
                self._path_version,
                with_path,
            )
        )

    def _on_heartbeat(self, sample: Any) -> None:
        name = sample.payload.to_bytes().decode("utf-8", "replace")
        with self._lock:
            if name == self._owner:
                self._heard_s = self._monotonic()

    def _on_operator_token(self, sample: Any) -> None:
        """The flying operator's token went away (its process ended): hover at the next tick."""
        import zenoh

        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.DELETE:
            with self._lock:
                if name == self._owner:
                    self._heard_s = -np.inf

    def _on_query(self, query: Any) -> None:
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            command = fleet_codec.decode_command(payload)
            error = self._admit(command)
        except InputDataError as exc:
            command, error = {}, str(exc)
        answer: dict[str, Any] = {"ok": False, "error": error}
        if error is None:
            job = _Job(command)
            self._jobs.put(job)
            if not job.done.wait(ANSWER_TIMEOUT_S):
                job.error = "the flight process did not run the command in time"
            answer = {"ok": True, "applied_s": job.applied_s}
            if job.error is not None:
                answer = {"ok": False, "error": job.error}
        query.reply(command_key(self._swarm), json.dumps(answer).encode("utf-8"))

    def _admit(self, command: dict[str, Any]) -> str | None:
        """Why ``command`` may not run (ownership, order), or None; takes ownership as asked.

        Commands are numbered by each operator process (``instance``) from 1, so a restarted
        operator is not taken for a late one; a refused command does not use up its number. An
        emergency landing is taken from any operator: it must always work.
        """
        name, seq = command["operator"], command["seq"]
        key = (name, command.get("instance", ""))
        with self._lock:
            if seq <= self._last_seq.get(key, 0):
                return f"late command {command['name']} (sequence {seq}) from {name}: not applied"
            if command["name"] == "emergency_land" and self._owner not in (None, name):
                log.warning("operator '%s' asks for an emergency landing", name)
                self._last_seq[key] = seq
                return None
            if self._owner not in (None, name) and not command.get("takeover"):
                return (
                    f"the swarm is flown by operator {self._owner!r}; start with --takeover to "
                    "take over"
                )
            self._last_seq[key] = seq
            if self._owner != name:
                log.warning("operator '%s' now flies the swarm", name)
            self._owner = name
            self._heard_s = self._monotonic()
            self._held_since_s, self._landed = None, False
        return None

    def _run_jobs(self) -> None:
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                return
            try:
                self._execute(job.command)
            except SwarmPaintError as exc:
                job.error = str(exc)
            except (KeyError, TypeError, ValueError) as exc:  # a command's args of the wrong form
                job.error = f"fleet command {job.command.get('name')} has malformed args: {exc!r}"
            except Exception as exc:  # a bug must not stop the flight loop: refuse, log, go on
                log.exception("fleet command %s failed", job.command.get("name"))
                job.error = f"{type(exc).__name__}: {exc}"
            job.applied_s = self._monotonic()
            job.done.set()

    def _execute(self, command: dict[str, Any]) -> None:
        name, args = command["name"], command.get("args", {})
        fleet = self._fleet
        if name == "heartbeat":
            return
        if name in ("land", "hover", "emergency_land"):
            getattr(fleet, name)()
        elif name == "take_off":
            fleet.take_off(args.get("height_m"))
        elif name == "follow_path":
            path = fleet_codec.path_from_json(args.get("path"))
            if path is None:
                raise InputDataError("follow_path needs a path")
            fleet.follow_path(
                path, args.get("shape"), args.get("spacing_m"), args.get("rotation_rad", 0.0)
            )
        elif name == "go_to_formation":
            fleet.go_to_formation(
                fleet_codec.layout_from_json(args["shape"]),
                args["center_m"],
                args.get("spacing_m"),
                args.get("rotation_rad", 0.0),
            )
        elif name == "set_formation_pose":
            fleet.set_formation_pose(
                args["center_m"],
                args.get("spacing_m"),
                args.get("rotation_rad", 0.0),
                None if args.get("shape") is None else fleet_codec.layout_from_json(args["shape"]),
            )

    def _watch_operator(self) -> None:
        """Hover once when the flying operator is silent for ``bus.operator_timeout_s``; land
        once it stays silent ``bus.operator_land_after_s`` longer."""
        bus = self._cfg.bus
        now_s = self._monotonic()
        with self._lock:
            silent_s = now_s - self._heard_s
            owner, held_since_s = self._owner, self._held_since_s
        if owner is None or silent_s <= bus.operator_timeout_s:
            return
        if held_since_s is None:
            if self._fleet.phase in FLYING:
                why = "left the bus" if np.isinf(silent_s) else f"silent for {silent_s:.2f} s"
                log.warning(
                    "operator %s %s: the swarm hovers, and lands in %g s unless an operator "
                    "commands it", owner, why, bus.operator_land_after_s,
                )  # fmt: skip
                self._fleet.hover()
            with self._lock:
                self._held_since_s = now_s
        elif now_s - held_since_s > bus.operator_land_after_s and not self._landed:
            if self._fleet.phase in FLYING:
                log.warning(
                    "operator %s gave no command for %g s after the hold: the swarm lands",
                    owner, bus.operator_land_after_s,
                )  # fmt: skip
                self._fleet.land()
            with self._lock:
                self._landed = True

    def _refuse_waiting(self, why: str) -> None:
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                return
            job.error = why
            job.done.set()
