"""``swarmpaint bench NAME [--json]``: run one benchmark and print its figures.

Benchmarks are modules named ``bench_<name>`` in :mod:`swarmpaint.experiments` (and, for the
operator server, in :mod:`swarmpaint.ui`, which no lower stage may import) that define
``DESCRIPTION: str``, ``run(args) -> dict`` (figures measured in this run) and
``format_text(result) -> str``; ``add_arguments(parser)`` is optional.

A benchmark module imports numpy and the stages it measures, so it is imported only when its
benchmark runs (or its own ``--help`` is asked for): ``swarmpaint --help`` and ``swarmpaint bench
--help`` list the benchmarks from the ``DESCRIPTION`` string literal in each module's source.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
import json
import pkgutil
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from swarmpaint import experiments, ui
from swarmpaint.app.cli import OneLineParser


@dataclass(frozen=True)
class _Bench:
    """A benchmark found on disk: its module's dotted name and its one-line description."""

    module: str
    description: str


def _benches() -> dict[str, _Bench]:
    """Every benchmark by name, found without importing the benchmark modules."""
    found = {}
    for package in (experiments, ui):
        for info in pkgutil.iter_modules(package.__path__):
            if info.name.startswith("bench_"):
                module = f"{package.__name__}.{info.name}"
                found[info.name.removeprefix("bench_")] = _Bench(module, _description(module))
    return dict(sorted(found.items()))


def _description(module: str) -> str:
    """``DESCRIPTION`` of ``module`` read from its source; imported only when it is no literal."""
    spec = importlib.util.find_spec(module)
    if spec is not None and spec.origin is not None and spec.origin.endswith(".py"):
        tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
        for node in tree.body:
            value = _assigned(node, "DESCRIPTION")
            if value is not None:
                try:
                    return str(ast.literal_eval(value))
                except ValueError:
                    break
    return str(importlib.import_module(module).DESCRIPTION)


def _assigned(node: ast.stmt, name: str) -> ast.expr | None:
    """The value that ``node`` assigns to the module-level ``name``, if it does."""
    if isinstance(node, ast.Assign) and any(
        isinstance(t, ast.Name) and t.id == name for t in node.targets
    ):
        return node.value
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return node.value if node.target.id == name else None
    return None


class _BenchParser(OneLineParser):
    """The parser of one benchmark: its module is imported, and its own arguments added, when it
    first parses (that is, when this benchmark is the one named on the command line)."""

    def __init__(self, *args: Any, bench: _Bench | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._bench = bench

    def parse_known_args(self, *args: Any, **kwargs: Any) -> Any:
        if self._bench is not None:
            module = importlib.import_module(self._bench.module)
            self._bench = None
            if hasattr(module, "add_arguments"):
                module.add_arguments(self)
            self.set_defaults(func=_runner(module))
        return super().parse_known_args(*args, **kwargs)


def register(sub: Any) -> None:
    """Add ``bench`` with one sub-command per benchmark module."""
    parser = sub.add_parser("bench", help="run a benchmark and print its figures")
    names = parser.add_subparsers(
        dest="bench", metavar="NAME", required=True, parser_class=_BenchParser
    )
    for name, bench in _benches().items():
        p = names.add_parser(
            name, help=bench.description, description=bench.description, bench=bench
        )
        p.add_argument("--json", action="store_true", help="print the figures as JSON")
        p.set_defaults(pipeline=_pipeline)


def _pipeline(*args: Any, **kwargs: Any) -> Any:
    """The app's run loop (:class:`~swarmpaint.app.runtime.Runtime`) for a benchmark that drives
    the whole pipeline (``bench soak``): the lower stages, where benchmarks live, cannot import it."""
    from swarmpaint.app.runtime import Runtime

    return Runtime(*args, **kwargs)


def _runner(module: ModuleType) -> Any:
    def run(args: argparse.Namespace) -> int:
        result = module.run(args)
        print(json.dumps(result, indent=2) if args.json else module.format_text(result))
        return 0

    return run
