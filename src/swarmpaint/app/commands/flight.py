"""``swarmpaint flight``: the swarm's fleet as a process of its own, commanded by operators on the bus.

It steps the fleet (potential field, safety filter, geofence) over ``--backend`` (the simulator by
default; ``bus`` for the drones of ``swarmpaint node`` processes; ``crazyflie --uris ...``) and
serves it to ``swarmpaint operator`` processes: their commands are accepted or refused with the
reason, and the fleet state is published every tick. Runs until ``Ctrl-C`` or ``SIGTERM``, then
lands every drone.
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from swarmpaint.app.commands.demo import add_backend_arguments, load_config
from swarmpaint.config import cli_type


def register(sub: Any) -> None:
    """Add the ``flight`` sub-command."""
    p = sub.add_parser(
        "flight", help="serve the swarm's fleet to operators on the bus", description=__doc__
    )
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    p.add_argument(
        "--drones",
        type=cli_type("swarm.n_drones"),
        metavar="N",
        help="number of drones (swarm.n_drones)",
    )
    add_backend_arguments(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from swarmpaint.app.backends import make_backend
    from swarmpaint.bus.flight import FlightServer
    from swarmpaint.signals import stop_on_signals
    from swarmpaint.swarm.fleet import Fleet
    from swarmpaint.vehicles.clock import WallClock

    cfg = load_config(args)
    # the simulator paced to real time, as drones are: operators see it fly at its real speed
    backend = make_backend(cfg, clock=WallClock())
    stop = threading.Event()
    with stop_on_signals(), Fleet(backend, cfg) as fleet:
        session = getattr(backend, "session", None)  # the bus backend already listens there
        server = FlightServer(cfg, fleet, session=session)
        print(
            f"flight: {fleet.n_drones} drones of swarm {cfg.bus.swarm!r} on {cfg.bus.endpoint}",
            flush=True,
        )
        server.run(stop)
    return 0
