"""``swarmpaint config [--file FILE]``: print every configuration field with value and unit."""

from __future__ import annotations

import argparse
from typing import Any

from swarmpaint import config


def register(sub: Any) -> None:
    """Add the ``config`` sub-command."""
    parser = sub.add_parser("config", help="show (and validate) the configuration")
    parser.add_argument("--config", metavar="FILE", help="TOML file to validate and show")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    cfg = config.load(args.config)
    for name, value, unit, doc in config.describe(cfg):
        print(f"{name:32} {value!s:>12} {unit:6} {doc}")
    return 0
