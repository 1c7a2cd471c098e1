"""``swarmpaint hand-model ensure|build|path``: get the MediaPipe hand model file in place.

``ensure`` builds the model only when it is missing or damaged (the set-up script calls it on every
run, so it returns at once when the model is there); ``build`` always rebuilds it; ``path`` prints
the model file SwarmPaint will load. See :mod:`swarmpaint.perception.hand_model`.
"""

from __future__ import annotations

import argparse
from typing import Any

from swarmpaint.files import check_output_file
from swarmpaint.perception import hand_model


def register(sub: Any) -> None:
    """Add ``hand-model`` with its ``ensure``, ``build`` and ``path`` actions."""
    parser = sub.add_parser(
        "hand-model",
        help="build or locate the MediaPipe hand model (offline, from a PyPI wheel)",
        description=hand_model.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name, help_text in (
        ("ensure", "build the model into the cache (or --out) only if it is missing"),
        ("build", "(re)build the model from the mediapipe 0.10.21 wheel"),
    ):
        p = actions.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--from-wheel", metavar="FILE", help="use this wheel, no download")
        p.add_argument("--out", metavar="PATH", help="where to write the model (default: cache)")
        p.set_defaults(func=_run_ensure if name == "ensure" else _run_build)
    p = actions.add_parser("path", help="print the model file that will be loaded")
    p.add_argument("--model", metavar="PATH", help="an explicit model path to check")
    p.set_defaults(func=_run_path)


def _run_ensure(args: argparse.Namespace) -> int:
    if args.out:
        check_output_file(args.out, "hand model")
    print(hand_model.ensure_model(args.out, args.from_wheel))
    return 0


def _run_build(args: argparse.Namespace) -> int:
    if args.out:
        check_output_file(args.out, "hand model")
    print(hand_model.build_model(args.out, args.from_wheel))
    return 0


def _run_path(args: argparse.Namespace) -> int:
    print(hand_model.resolve_model_path(args.model))
    return 0
