"""``swarmpaint trajectory process IN.csv --out OUT.csv [--method NAME] [--config FILE]``.

Reads a drawn path (``t_s,x_px,y_px[,palm_px]``), runs the trajectory pipeline of paper III.C
(smooth, pixels to metres by Eq. 1, geofence, equal spacing, timing by flight speed) and writes
``t_s,x_m,y_m,z_m``.
"""

from __future__ import annotations

import argparse
from typing import Any

from swarmpaint import config
from swarmpaint.errors import InputDataError
from swarmpaint.files import check_output_file


def register(sub: Any) -> None:
    """Add ``trajectory`` with its ``process`` sub-command."""
    parser = sub.add_parser("trajectory", help="process drawn paths into flyable timed paths")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    process = actions.add_parser(
        "process",
        help="smooth, map to metres, space evenly and time a drawn path (CSV in, CSV out)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    process.add_argument("input", metavar="IN.csv", help="drawn path: t_s,x_px,y_px[,palm_px]")
    process.add_argument("--out", metavar="OUT.csv", required=True, help="processed path to write")
    process.add_argument(
        "--method",
        metavar="NAME",
        help=f"smoother, one of {', '.join(config.SMOOTHERS)} (default: trajectory.method of "
        f"the configuration, {config.TrajectoryConfig().method})",
    )
    process.add_argument("--config", metavar="FILE", help="TOML configuration file")
    process.set_defaults(func=_process)


def _process(args: argparse.Namespace) -> int:
    # numpy and scipy load here, not when the parser is built.
    from swarmpaint.trajectory.csvio import read_drawn_csv, write_path_csv
    from swarmpaint.trajectory.processing import process_path

    cfg = config.load(args.config)
    check_output_file(args.out, "processed path", inputs=(args.input,))
    t_s, points_px, palm_px = read_drawn_csv(args.input, cfg.screen)
    try:
        path = process_path(t_s, points_px, palm_px, cfg, method=args.method)
    except InputDataError as exc:  # the reader names the file; smoothing errors do not
        raise InputDataError(f"{args.input}: {exc}") from None
    write_path_csv(args.out, path)
    method = args.method or cfg.trajectory.method
    print(
        f"{len(t_s)} samples -> {len(path.t_s)} points, {path.duration_s:.2f} s at "
        f"{cfg.trajectory.speed_mps} m/s, method {method}: {args.out}"
    )
    return 0
