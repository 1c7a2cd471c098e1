"""The ``swarmpaint`` command line.

Each module in :mod:`swarmpaint.app.commands` adds one sub-command through ``register(subparsers)``
and sets ``func(args) -> int`` on its parser. Domain errors are printed as one clear line and
exit with status 2 instead of a traceback.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import logging
import os
import pkgutil
import signal
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from swarmpaint import __version__
from swarmpaint.app import commands
from swarmpaint.app.quiet import quiet_native_logs
from swarmpaint.errors import SwarmPaintError
from swarmpaint.signals import Interrupted, stop_on_signals

log = logging.getLogger("swarmpaint")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and exit status 2), not a usage block.

    Sub-command parsers inherit it (``add_subparsers`` makes parsers of the parent's class).
    """

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command found in :mod:`swarmpaint.app.commands`."""
    parser = OneLineParser(prog="swarmpaint", description="Fly a drone swarm with hand gestures.")
    parser.add_argument("--version", action="version", version=f"swarmpaint {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    _verbose_everywhere(parser)
    return parser


def _sub_commands(parser: argparse.ArgumentParser) -> list[argparse._SubParsersAction[Any]]:
    """The sub-command groups of ``parser`` (argparse lists them only among its actions)."""
    return [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]


def _command_parser(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> argparse.ArgumentParser:
    """The parser of the (sub-)sub-command ``args`` chose (``gestures train``)."""
    for group in _sub_commands(parser):
        chosen = getattr(args, group.dest, None)
        if chosen in group.choices:
            return _command_parser(group.choices[chosen], args)
    return parser


def _flag_of(parser: argparse.ArgumentParser, dest: str) -> str:
    """The option of ``parser`` that sets ``dest`` (``--out``); a positional's name."""
    for action in parser._actions:
        if action.dest == dest:
            if not action.option_strings:
                return str(action.metavar or dest.upper())
            return max(action.option_strings, key=len)
    return dest


def _verbose_everywhere(parser: argparse.ArgumentParser) -> None:
    """``-v`` after any sub-command too (``swarmpaint fly -v``), not only before it; given after
    the sub-command, its count replaces one given before."""
    for group in _sub_commands(parser):
        for child in group.choices.values():
            child.add_argument(
                "-v",
                "--verbose",
                action="count",
                default=argparse.SUPPRESS,
                help="more log output (-vv: debug)",
            )
            _verbose_everywhere(child)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit status.

    Run as the console script (``argv`` None) and without ``-vv``, the native libraries'
    diagnostics are silenced (:mod:`swarmpaint.app.quiet`).
    """
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # named by the command they were given to, not by `swarmpaint` alone
        _command_parser(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    empty = [k for k, v in vars(args).items() if isinstance(v, str) and not v.strip()]
    if empty:  # `--out ""` would write into the current folder, `--config ""` read it
        command = _command_parser(parser, args)
        name = _flag_of(command, empty[0])
        parser.exit(2, f"{command.prog}: error: {name} is empty: give a value\n")
    if argv is None and args.verbose < 2:
        quiet_native_logs()
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.verbose < 2:  # cflib logs each link error with its traceback; SwarmPaint names them
        logging.getLogger("cflib").setLevel(logging.CRITICAL)
    try:
        with stop_on_signals():  # SIGTERM and SIGHUP stop any command as Ctrl-C does
            status: int = args.func(args)
        if sys.stdout is not None:  # None when the command was started with it closed (>&-)
            sys.stdout.flush()  # a full disk or a closed pipe shows here, not as Python exits
    except SwarmPaintError as exc:
        print(f"swarmpaint {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        by = (
            f" by {exc.signal_name}"
            if isinstance(exc, Interrupted) and exc.signal_name != "SIGINT"
            else ""
        )
        print(f"swarmpaint {args.command}: interrupted{by}", file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.errno not in _OUTPUT_ERRNOS:
            raise
        # what is still buffered for standard output cannot be written either
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        if exc.errno == errno.EPIPE:  # the reader stopped (`| head`): quiet, as Unix tools are
            return 128 + signal.SIGPIPE
        print(
            f"swarmpaint {args.command}: error: cannot write the output: {exc.strerror}",
            file=sys.stderr,
        )
        return 2
    return status


_OUTPUT_ERRNOS = {errno.ENOSPC, errno.EPIPE, errno.EIO, errno.EDQUOT}
"""Errors of writing standard output (a full disk, a closed pipe) that end a command in one line."""


if __name__ == "__main__":
    sys.exit(main())
