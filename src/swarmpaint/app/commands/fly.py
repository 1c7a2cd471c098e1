"""``swarmpaint fly``: a scripted mission in the simulator or on Crazyflies, with a report and plots.

Take off, fly a 1 m square, circle or triangle as a grid formation (its centre on the shape), change
to a formation of that shape, land (paper III.A-III.E end to end without a hand). With
``--formation FILE.svg|FILE.png|FILE.csv`` or ``--show FILE.toml`` the drones instead take off,
fly that formation or keyframed show (validated first, docs/show-files.md) and land. The flight zone
grows automatically to hold the drones in the simulator (on Crazyflies, ``--uris``, it is the
configured geofence); ``DIR/report.json`` and PNG plots record the flight. The
mission itself is :mod:`swarmpaint.app.mission`.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from swarmpaint.app.commands.demo import add_backend_arguments, load_config
from swarmpaint.config import cli_type, number_type
from swarmpaint.errors import ConfigError, FlightError
from swarmpaint.files import check_output_dir

if TYPE_CHECKING:
    from swarmpaint.config import Config
    from swarmpaint.experiments.report import MissionRecord
    from swarmpaint.swarm.shows import ShowPlan

SHAPES = ("square", "circle", "triangle")
"""Choices of ``--shape``: :data:`swarmpaint.app.mission.PATH_SHAPES` by name."""


def register(sub: Any) -> None:
    """Add the ``fly`` sub-command."""
    parser = sub.add_parser(
        "fly",
        help="fly a scripted mission (simulator or Crazyflies) and write a report",
        description=__doc__,
    )
    parser.add_argument("--shape", choices=SHAPES, default="square", help="path and formation")
    planned = parser.add_mutually_exclusive_group()
    planned.add_argument(
        "--formation",
        metavar="FILE",
        help="instead of the path and shape: take off, fly into the formation of an SVG drawing "
        "(its paths, scaled to the flight plane), an image's figure (PNG, JPEG, BMP, WebP) or a "
        "CSV of x_m,y_m,z_m slots, land",
    )
    planned.add_argument(
        "--show",
        metavar="FILE.toml",
        help="instead of the path and shape: take off, fly a keyframed show file (or a bundled "
        "show's name, see `swarmpaint show list`) after validating it, land",
    )
    parser.add_argument(
        "--fill",
        action="store_true",
        help="--formation SVG or image: fill its area instead of its outline",
    )
    parser.add_argument(
        "--drones",
        type=cli_type("swarm.n_drones"),
        default=None,
        help="number of drones (config: swarm.n_drones)",
    )
    parser.add_argument("--out", metavar="DIR", default="out/fly", help="report folder (out/fly)")
    parser.add_argument(
        "--headless", action="store_true", help="no live window (default without a display)"
    )
    parser.add_argument("--config", metavar="FILE", help="TOML configuration file")
    parser.add_argument(
        "--seed", type=number_type(int, 0, 2**32 - 1), default=0, help="seed of the simulated gusts"
    )
    add_backend_arguments(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    # The simulator, the swarm stack and matplotlib load here, not when the parser is built.
    from swarmpaint.app.mission import MISSION_PHASES, LiveView, fly_mission
    from swarmpaint.app.show_runs import SHOW_PHASES
    from swarmpaint.experiments.report import record_so_far
    from swarmpaint.signals import stop_on_signals

    cfg = load_config(args)
    if args.fill and not args.formation:
        raise ConfigError("--fill fills a --formation figure: give --formation FILE as well")
    check_output_dir(args.out, "report folder")
    n = cfg.swarm.n_drones
    if n < 1:
        raise ConfigError(f"--drones {n}: need at least one drone")
    live = None if args.headless or not os.environ.get("DISPLAY") else LiveView()
    planned = _planned(args, cfg, n)
    started = time.perf_counter()
    try:
        with stop_on_signals():  # SIGTERM and SIGHUP land the drones as Ctrl-C does
            if planned is None:
                record, cfg = fly_mission(
                    cfg, n, args.shape, args.seed, on_tick=live.update if live else None
                )
            else:
                from swarmpaint.app.show_runs import fly_show

                plan, cfg = planned
                record = fly_show(cfg, plan, args.seed, on_tick=live.update if live else None)
    except (FlightError, KeyboardInterrupt) as exc:  # the flight so far is reported all the same
        so_far = record_so_far(exc)
        if so_far is not None:
            why = (
                str(exc) if isinstance(exc, FlightError) else getattr(exc, "signal_name", "SIGINT")
            )
            _report(args, cfg, planned, so_far, time.perf_counter() - started, stopped_by=why)
        raise
    report = _report(args, cfg, planned, record, time.perf_counter() - started)
    phases = list(MISSION_PHASES) if planned is None else list(SHOW_PHASES)
    ok = (
        report["phases_completed"] == phases
        and report["separation_violations"] == 0
        and report["geofence_violations"] == 0
        and report["drones_withdrawn"] == 0
    )
    return 0 if ok else 1


def _report(
    args: argparse.Namespace,
    cfg: Config,
    planned: tuple[ShowPlan, Config] | None,
    record: MissionRecord,
    wall_s: float,
    **extra: Any,
) -> dict[str, Any]:
    """Write ``report.json`` and the plots of ``record`` into ``--out``, print the summary."""
    from swarmpaint.experiments.plots import write_plots
    from swarmpaint.experiments.report import summarize, write_report

    report = summarize(
        record,
        shape=args.shape if planned is None else Path(args.formation or args.show).name,
        backend=cfg.vehicle.backend,
        seed=args.seed,
        wall_time_s=round(wall_s, 3),
        real_time_factor=round(float(record.time_s[-1]) / max(wall_s, 1e-9), 2),
        **extra,
    )
    out = Path(args.out)
    files = [write_report(out / "report.json", report), *write_plots(record, out, cfg.swarm.r0_m)]
    _print_summary(report, files)
    return report


def _planned(args: argparse.Namespace, cfg: Config, n: int) -> tuple[ShowPlan, Config] | None:
    """The validated show plan of ``--show`` or ``--formation`` and the config it flies in;
    None for the path-and-shape mission."""
    from swarmpaint.app.show_runs import checked, formation_show, load_checked_show, zoned_check
    from swarmpaint.swarm.shows import show_path

    if args.show:
        return load_checked_show(show_path(args.show), cfg, n)
    if args.formation:
        check, cfg = zoned_check(cfg, formation_show(args.formation, cfg, n, fill=args.fill), n)
        return checked(check), cfg
    return None


def _print_summary(report: dict[str, Any], files: list[Path]) -> None:
    sep = report["min_separation_m"]
    print(
        f"fly {report['shape']}: {report['drones']} drones, {report['duration_s']:.1f} s "
        f"{'simulated' if report['backend'] == 'simulator' else 'flown'} "
        f"({report['real_time_factor']:.1f}x real time), zone "
        f"{report['zone_size_m'][0]:g} x {report['zone_size_m'][1]:g} x {report['zone_size_m'][2]:g} m"
    )
    print(f"  phases completed: {', '.join(report['phases_completed'])}")
    if report["drones_withdrawn"]:
        print(f"  drones lost in flight (link or battery): {report['drones_withdrawn']}")
    print(
        f"  min separation {'n/a (one drone)' if sep is None else f'{sep:.3f} m'} "
        f"(safety {report['safety_distance_m']} m), violations: separation "
        f"{report['separation_violations']}, geofence {report['geofence_violations']}"
    )
    if report["mean_tracking_error_m"] is not None:  # a show or formation follows no path
        print(
            f"  tracking error: mean {report['mean_tracking_error_m']} m, "
            f"max {report['max_tracking_error_m']} m"
        )
    for path in files:
        print(f"  wrote {path}")
