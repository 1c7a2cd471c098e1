"""``swarmpaint run``: fly the simulated swarm live from the webcam (issue 4, paper III.A).

Webcam -> MediaPipe hand tracker -> gesture classifier -> stabilizer -> operator session ->
simulated swarm, with the operator screen in the browser. Without a camera the page says so and
still offers mouse drawing and the take-off / land / emergency buttons. ``--record FILE`` saves
the session's landmark stream (every tracked frame, no images), line by line as it comes, for
``swarmpaint demo --recording FILE`` to replay; ``--record FILE.mcap`` records the whole session
instead (docs/recordings.md), ``--foxglove`` serves it live to Foxglove. ``--camera FILE`` plays a video file as the
camera (its end counts as a lost camera). Ctrl-C, SIGTERM and SIGHUP land the swarm, close the
recording and print how the run went.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from swarmpaint.app.commands.demo import add_backend_arguments, add_screen_arguments, load_config
from swarmpaint.app.commands.replay import add_record_arguments, live_options
from swarmpaint.config import cli_type, number_type
from swarmpaint.files import check_output_file


def register(sub: Any) -> None:
    """Add the ``run`` sub-command."""
    p = sub.add_parser("run", help="fly the simulated swarm live with your hand (webcam)")
    p.add_argument(
        "--camera",
        type=camera_arg,
        default=0,
        metavar="N|VIDEO",
        help="webcam index (default 0), or a video file played as the camera",
    )
    p.add_argument(
        "--port", type=number_type(int, 0, 65535), help="HTTP port (default: ui.port of the config)"
    )
    p.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    p.add_argument(
        "--drones",
        type=cli_type("swarm.n_drones"),
        metavar="N",
        help="number of drones (swarm.n_drones)",
    )
    p.add_argument(
        "--record",
        metavar="FILE",
        help="save the session's hand landmarks to this recording (.jsonl or .jsonl.gz), or the "
        "whole session to an MCAP file (.mcap)",
    )
    add_screen_arguments(p)
    add_backend_arguments(p)
    add_record_arguments(p, None)
    p.set_defaults(func=_run)


def camera_arg(text: str) -> int | str:
    """``--camera``: a webcam index, or the path of a video file that exists."""
    if text.isdigit():
        return int(text)
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a webcam index nor a video file: give a number or a file"
        )
    return text


def _run(args: argparse.Namespace) -> int:
    from swarmpaint.app.operator_runs import serve  # the pipeline loads only when it runs

    cfg = load_config(args)
    if args.record is not None:
        check_output_file(args.record, "recording")
    check_output_file(cfg.gestures.calibration_out, "personal model (gestures.calibration_out)")
    port = cfg.ui.port if args.port is None else args.port
    return serve(
        cfg,
        port,
        not args.no_browser,
        camera_index=args.camera,
        announce=print,
        record=args.record,
        live=live_options(args),
    )
