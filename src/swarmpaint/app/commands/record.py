"""``swarmpaint record --out FILE.mcap``: join the bus and record the swarm's fleet to MCAP.

Every fleet state the flight process publishes, and the commanded path whenever it changes, goes
into a session recording (docs/recordings.md): ``swarmpaint replay FILE --fleet-only`` plays it
back, Foxglove opens it. Runs until ``Ctrl-C`` or ``SIGTERM``, or for ``--seconds`` of fleet time.
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from swarmpaint.app.commands.demo import add_bus_arguments, load_config
from swarmpaint.app.commands.replay import check_mcap_output
from swarmpaint.config import number_type


def register(sub: Any) -> None:
    """Add the ``record`` sub-command."""
    p = sub.add_parser("record", help="record a swarm on the bus to MCAP", description=__doc__)
    p.add_argument("--out", metavar="FILE.mcap", required=True, help="the recording to write")
    p.add_argument(
        "--seconds",
        type=number_type(float, 0.1, 86400.0, "s"),
        help="stop after this much fleet time (default: until Ctrl-C)",
    )
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    add_bus_arguments(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from swarmpaint.app.recordings.bus_recorder import record_bus
    from swarmpaint.signals import Interrupted, stop_on_signals

    cfg = load_config(args)
    check_mcap_output(args.out, flag="--out")
    stop = threading.Event()
    print(f"waiting for swarm {cfg.bus.swarm!r} on {cfg.bus.endpoint}", flush=True)

    def joined(drones: int) -> None:
        print(f"recording swarm {cfg.bus.swarm!r} ({drones} drones) to {args.out}", flush=True)

    try:
        with stop_on_signals():
            count = record_bus(cfg, args.out, args.seconds, stop, on_first=joined)
    except (Interrupted, KeyboardInterrupt):
        print(f"stopped: {args.out} is complete")
        return 0
    print(f"recorded {count} fleet states to {args.out}")
    return 0
