"""``swarmpaint ui-bench [--drones N ...] [--frames N] [--json]``: measure the operator server."""

from __future__ import annotations

import argparse
import json
from typing import Any

from swarmpaint.ui import measure


def register(sub: Any) -> None:
    """Add the ``ui-bench`` sub-command."""
    parser = sub.add_parser("ui-bench", help=measure.DESCRIPTION, description=measure.DESCRIPTION)
    measure.add_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    result = measure.run(args)
    print(json.dumps(result, indent=2) if args.json else measure.format_text(result))
    return 0
