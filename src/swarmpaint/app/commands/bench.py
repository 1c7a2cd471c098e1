"""``swarmpaint bench NAME [--json]``: run one benchmark and print its figures.

Benchmarks are modules named ``bench_<name>`` in :mod:`swarmpaint.experiments` (and, for the
operator server, in :mod:`swarmpaint.ui`, which no lower stage may import) that define
``DESCRIPTION: str``, ``run(args) -> dict`` (figures measured in this run) and
``format_text(result) -> str``; ``add_arguments(parser)`` is optional.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
from types import ModuleType
from typing import Any

from swarmpaint import experiments, ui


def _benches() -> dict[str, ModuleType]:
    found = {}
    for package in (experiments, ui):
        for info in pkgutil.iter_modules(package.__path__):
            if info.name.startswith("bench_"):
                found[info.name.removeprefix("bench_")] = importlib.import_module(
                    f"{package.__name__}.{info.name}"
                )
    return dict(sorted(found.items()))


def register(sub: Any) -> None:
    """Add ``bench`` with one sub-command per benchmark module."""
    parser = sub.add_parser("bench", help="run a benchmark and print its figures")
    names = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name, module in _benches().items():
        p = names.add_parser(name, help=module.DESCRIPTION, description=module.DESCRIPTION)
        p.add_argument("--json", action="store_true", help="print the figures as JSON")
        if hasattr(module, "add_arguments"):
            module.add_arguments(p)
        p.set_defaults(func=_runner(module))


def _runner(module: ModuleType) -> Any:
    def run(args: argparse.Namespace) -> int:
        result = module.run(args)
        print(json.dumps(result, indent=2) if args.json else module.format_text(result))
        return 0

    return run
