"""Recording a swarm on the bus: every fleet state the flight process publishes, to MCAP.

The recorder joins the bus like any operator (it sends no command) and writes each fleet state,
and the commanded path whenever it changes, with the :class:`SessionWriter` of a session, as
``/swarmpaint/fleet`` and ``/swarmpaint/path``: ``swarmpaint replay FILE --fleet-only`` plays it
back to the operator screen and Foxglove opens it with the shipped layout. Fleet states out of
order are dropped; a crash loses at most the last second, as for any session recording. Times
are seconds since the first recorded state (the flight's own clock, re-based).
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from swarmpaint.app.recordings.messages import TOPIC_FLEET, TOPIC_PATH, PathMessage
from swarmpaint.app.recordings.writer import SessionWriter
from swarmpaint.bus import fleet_codec
from swarmpaint.bus.zenoh_session import check_name, fleet_state_key, open_session
from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.signals import signals_deferred

log = logging.getLogger(__name__)

POLL_S = 0.2
"""How often the recorder looks at its stop event while the bus is quiet [s]."""


def record_bus(
    cfg: Config,
    out: str | Path,
    seconds: float | None = None,
    stop: threading.Event | None = None,
    on_first: Callable[[int], None] | None = None,
) -> int:
    """Record the fleet of ``cfg.bus`` to ``out`` until ``stop`` is set, or for ``seconds`` of
    fleet time; returns the fleet states written. ``on_first(drones)`` is called when the first
    fleet state is in the recording: from then on nothing the flight publishes is missed."""
    swarm = check_name(cfg.bus.swarm, "bus.swarm")
    stop = stop if stop is not None else threading.Event()
    inbox: queue.Queue[bytes] = queue.Queue()
    session = open_session(cfg.bus, listen=False)
    meta = {"source": "bus", "swarm": swarm, "endpoint": cfg.bus.endpoint}
    count = 0
    try:
        subscriber = session.declare_subscriber(
            fleet_state_key(swarm), lambda sample: inbox.put(sample.payload.to_bytes())
        )
        with SessionWriter(cfg, out, meta=meta) as writer:
            last_seq, version, path, first_s = 0, -1, None, None
            while not stop.is_set():
                try:
                    data = inbox.get(timeout=POLL_S)
                    seq, state, info = fleet_codec.decode_fleet_state(data)
                    carried = fleet_codec.path_from_json(info["path"]) if "path" in info else None
                except queue.Empty:
                    continue
                except InputDataError as exc:
                    log.debug("dropped a fleet state: %s", exc)
                    continue
                if seq <= last_seq:
                    continue
                last_seq = seq
                if first_s is None:
                    first_s = state.time_s
                # The flight stamps states with its own process's clock; a recording's loop
                # time starts at 0 s with its first state, as a session's does.
                t_s = state.time_s - first_s
                with signals_deferred():  # a stop signal never splits a state from its path
                    if "path" in info and int(info["path_version"]) != version:
                        version, path = int(info["path_version"]), carried
                        writer.write(TOPIC_PATH, t_s, PathMessage(t_s, version, path))
                    writer.write(TOPIC_FLEET, t_s, replace(state, time_s=t_s, path=path))
                count += 1
                if count == 1 and on_first is not None:
                    on_first(state.n_drones)
                if seconds is not None and t_s >= seconds:
                    break
        subscriber.undeclare()
    finally:
        session.close()
    return count
