"""``swarmpaint node``: own some of a swarm's drones on the bus (a radio's, or a simulated slice).

``--offset K --drones N`` serves the swarm's drones K .. K+N-1 in the simulator, each on its place
of the swarm's start grid (``swarm.n_drones`` drones in all); ``--uris URI ...`` serves real or
emulated Crazyflies instead (one drone per URI). The flight process (``swarmpaint fly|demo|run
--backend bus``) flies every node's drones as one swarm. Runs until ``Ctrl-C`` or ``SIGTERM``, then
lands what still flies.
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from swarmpaint.app.commands.demo import add_bus_arguments, load_config
from swarmpaint.config import cli_type, number_type
from swarmpaint.errors import ConfigError


def register(sub: Any) -> None:
    """Add the ``node`` sub-command."""
    p = sub.add_parser(
        "node", help="serve some of a swarm's drones on the bus", description=__doc__
    )
    p.add_argument("--name", required=True, help="this node's name: letters, digits, - and _")
    p.add_argument(
        "--offset",
        type=number_type(int, 0, 100000),
        default=0,
        help="the swarm-wide index of this node's first drone (0)",
    )
    p.add_argument(
        "--drones",
        type=cli_type("swarm.n_drones"),
        metavar="N",
        help="how many simulated drones this node serves (with --uris: one per URI)",
    )
    p.add_argument(
        "--swarm-size",
        type=cli_type("swarm.n_drones"),
        metavar="N",
        help="drones in the whole swarm, for the start grid (default: swarm.n_drones)",
    )
    p.add_argument("--uris", nargs="+", metavar="URI", help="Crazyflies this node serves")
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    add_bus_arguments(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from swarmpaint.bus.node import Node
    from swarmpaint.signals import Interrupted, stop_on_signals
    from swarmpaint.vehicles.backend import VehicleBackend
    from swarmpaint.vehicles.clock import WallClock
    from swarmpaint.vehicles.layout import floor_grid
    from swarmpaint.vehicles.simulator import QuadrotorSimulator

    drones, args.drones = args.drones, None  # --drones is this node's count, not the swarm's
    cfg = load_config(args)
    if args.swarm_size is not None:
        cfg = cfg.replace("swarm", n_drones=args.swarm_size)
    backend: VehicleBackend
    if args.uris:
        from swarmpaint.vehicles.crazyflie import CrazyflieBackend

        backend = CrazyflieBackend(cfg)
    else:
        count = drones or 1
        total = max(cfg.swarm.n_drones, args.offset + count)
        if args.offset + count > total:
            raise ConfigError(f"--offset {args.offset} --drones {count} is beyond the swarm")
        start = floor_grid(total, cfg.zone, cfg.vehicle.floor_spacing_m)
        backend = QuadrotorSimulator(
            count,
            cfg.vehicle,
            cfg.zone,
            start_positions_m=start[args.offset : args.offset + count],
            clock=WallClock(),
        )
    node = Node(cfg, args.name, args.offset, backend)
    stop = threading.Event()
    print(
        f"node {args.name}: drones {args.offset}-{args.offset + backend.n_drones - 1} on "
        f"{cfg.bus.endpoint}; they fly when `swarmpaint flight` sends setpoints (Ctrl-C lands "
        "them and stops)",
        flush=True,
    )
    try:
        with stop_on_signals():
            node.run(stop)
    except (Interrupted, KeyboardInterrupt):
        stop.set()
        raise
    return 0
