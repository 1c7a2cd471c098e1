"""``swarmpaint operator``: the hand (webcam or recording), gestures and session as a process of its own.

It runs the same pipeline as ``swarmpaint run`` (``--camera``) or ``swarmpaint demo``
(``--recording``; the bundled recording by default) and serves the operator screen, but the fleet
it commands is the one a ``swarmpaint flight`` process serves on the bus. Only one operator flies a
swarm at a time; ``--takeover`` takes it over from another.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from swarmpaint.app.commands.demo import add_bus_arguments, add_screen_arguments, load_config
from swarmpaint.app.commands.replay import add_record_arguments, check_mcap_output, live_options
from swarmpaint.config import number_type
from swarmpaint.files import check_output_dir


def register(sub: Any) -> None:
    """Add the ``operator`` sub-command."""
    p = sub.add_parser("operator", help="fly a swarm on the bus by hand", description=__doc__)
    p.add_argument("--name", default="operator", help="this operator's name on the bus (operator)")
    p.add_argument(
        "--takeover", action="store_true", help="take the swarm over from another operator"
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument(
        "--recording", metavar="FILE", help="a landmark recording instead of a camera"
    )
    source.add_argument("--camera", type=number_type(int, 0, 99), help="webcam index (live)")
    p.add_argument(
        "--headless", action="store_true", help="recording only: no browser, write a report"
    )
    p.add_argument("--out", metavar="DIR", default="operator_out", help="report folder (headless)")
    p.add_argument("--port", type=number_type(int, 0, 65535), help="HTTP port (default: ui.port)")
    p.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    add_screen_arguments(p)
    add_bus_arguments(p)
    add_record_arguments(p, "record this operator's whole session to an MCAP file")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from swarmpaint.app.operator_runs import run_demo_headless, serve
    from swarmpaint.experiments.make_demo_recording import bundled_demo_path
    from swarmpaint.perception.recording import read_recording

    cfg = load_config(args).replace("bus", operator=args.name, takeover=args.takeover)
    port = cfg.ui.port if args.port is None else args.port
    check_mcap_output(args.record)
    live = live_options(args)
    if args.camera is not None:
        return serve(
            cfg,
            port,
            not args.no_browser,
            camera_index=args.camera,
            announce=print,
            record=args.record,
            live=live,
        )
    recording = args.recording or bundled_demo_path()
    if args.headless:
        check_output_dir(args.out, "report folder")
        report = run_demo_headless(
            cfg, recording, args.out, record=args.record, live=live, announce=print
        )
        keys = ("command_names", "phases_completed", "separation_violations", "geofence_violations")
        print(json.dumps({k: report[k] for k in keys}, indent=2))
        print(f"report: {args.out}/report.json, plots: {', '.join(report['plots'])}")
        return 0
    _, frames = read_recording(recording, cfg.recording)
    return serve(
        cfg, port, not args.no_browser, frames=frames, announce=print, record=args.record, live=live
    )
