"""``swarmpaint show check FILE.toml --drones N``: validate a keyframed show before flight.

Lays the show out for N drones in the zone it would fly in (the simulator's zone grows to the
show's ``zone_m``; ``--backend crazyflie`` checks against the configured geofence) and prints,
keyframe by keyframe, the closest two drones, the longest move into it, the peak speed and
acceleration it needs and the closest approach on the way (docs/show-files.md). Exit status 0
when every keyframe passes, 1 when one fails (each failure is named), 2 for a bad file.
``swarmpaint show list`` prints the bundled shows.
"""

from __future__ import annotations

import argparse
from typing import Any

from swarmpaint.app.commands.demo import add_backend_arguments, load_config
from swarmpaint.config import cli_type


def register(sub: Any) -> None:
    """Add ``show`` with its ``check`` and ``list`` sub-commands."""
    parser = sub.add_parser("show", help="keyframed drone shows: check a show file")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = actions.add_parser(
        "check",
        help="validate a show file for N drones (speed, acceleration, spacing, geofence)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    check.add_argument("file", metavar="FILE.toml", help="show file (or a bundled show's name)")
    check.add_argument(
        "--drones",
        type=cli_type("swarm.n_drones"),
        metavar="N",
        help="number of drones (config: swarm.n_drones)",
    )
    check.add_argument("--config", metavar="FILE", help="TOML configuration file")
    add_backend_arguments(check)
    check.set_defaults(func=_check)
    listing = actions.add_parser("list", help="list the bundled shows")
    listing.set_defaults(func=_list)


def _check(args: argparse.Namespace) -> int:
    # numpy, scipy and the swarm stack load here, not when the parser is built.
    from swarmpaint.app.show_runs import zoned_check
    from swarmpaint.swarm.shows import load_show, show_path

    cfg = load_config(args)
    show = load_show(show_path(args.file))
    result, cfg = zoned_check(cfg, show, cfg.swarm.n_drones)
    zone = cfg.zone
    print("\n".join(result.lines()))
    print(
        f"  zone {zone.size_x_m:g} x {zone.size_y_m:g} x {zone.size_z_m:g} m ({cfg.vehicle.backend})"
    )
    return 0 if result.ok else 1


def _list(args: argparse.Namespace) -> int:
    from swarmpaint.swarm.shows import bundled_shows

    for name, path in bundled_shows().items():
        print(f"{name}: {path}")
    return 0
