"""``swarmpaint config [--config FILE] [--toml | --markdown]``: show and validate the configuration.

Plain output lists every field with value, unit and meaning; ``--toml`` prints a complete
configuration file to start from (it loads back to the same values); ``--markdown`` prints the
reference table of the documentation (its configuration page is built from :func:`to_markdown`).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from swarmpaint import config
from swarmpaint.errors import ConfigError, ModelError


def register(sub: Any) -> None:
    """Add the ``config`` sub-command."""
    parser = sub.add_parser("config", help="show (and validate) the configuration")
    parser.add_argument("--config", metavar="FILE", help="TOML file to validate and show")
    form = parser.add_mutually_exclusive_group()
    form.add_argument("--toml", action="store_true", help="print a complete TOML file")
    form.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.set_defaults(func=_run)


def to_toml(cfg: config.Config) -> str:
    """A TOML file holding every field of ``cfg``, each with its unit and meaning as a comment."""
    lines: list[str] = []
    section = ""
    for name, value, unit, doc in config.describe(cfg):
        table, key = name.split(".", 1)
        if table != section:
            lines += ["", f"[{table}]"] if lines else [f"[{table}]"]
            section = table
        note = f"  # {unit}, {doc}" if unit else f"  # {doc}"
        lines.append(f"{key} = {json.dumps(value)}{note.rstrip(', ')}")
    return "\n".join(lines) + "\n"


def to_markdown(cfg: config.Config) -> str:
    """A Markdown table of every field of ``cfg``: name, value, unit and meaning."""
    rows = ["| field | default | unit | meaning |", "|---|---|---|---|"]
    for name, value, unit, doc in config.describe(cfg):
        rows.append(f"| `{name}` | `{json.dumps(value)}` | {unit} | {doc} |")
    return "\n".join(rows) + "\n"


def _run(args: argparse.Namespace) -> int:
    cfg = config.load(args.config)
    if args.config:  # a file to validate: one gesture doing two things in a mode is refused too
        from swarmpaint.session.modes import GestureMap  # loads numpy: only when there is a file

        try:
            GestureMap(cfg)
        except ConfigError as exc:
            raise ConfigError(f"{args.config}: {exc}") from None
        if cfg.gestures.model:  # the model a run would fly with is read as the run reads it
            from swarmpaint.gestures.classifier import load_configured

            try:
                load_configured(cfg.gestures)
            except ModelError as exc:
                raise ConfigError(f"{args.config}: gestures.model: {exc}") from None
    if args.toml:
        print(to_toml(cfg), end="")
    elif args.markdown:
        print(to_markdown(cfg), end="")
    else:
        for name, value, unit, doc in config.describe(cfg):
            print(f"{name:32} {value!s:>12} {unit:6} {doc}")
    return 0
