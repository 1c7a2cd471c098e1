"""``swarmpaint demo``: replay the bundled hand session through the real pipeline (issue 4).

The recording (made with the synthetic hand, landmarks only) is classified frame by frame by the
shipped gesture model, stabilized, turned into commands by the operator session and flown by the
simulated swarm (or Crazyflies, ``--backend crazyflie --uris ...``), while the operator screen
shows it all. ``--headless --out DIR`` runs it as fast
as the CPU allows and writes ``DIR/report.json`` and PNG plots instead.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from swarmpaint import config
from swarmpaint.app.commands.replay import add_record_arguments, check_mcap_output, live_options
from swarmpaint.config import cli_type, number_type
from swarmpaint.errors import ConfigError
from swarmpaint.files import check_output_dir, check_output_file


def register(sub: Any) -> None:
    """Add the ``demo`` sub-command."""
    p = sub.add_parser("demo", help="fly the simulated swarm from a recorded hand session")
    p.add_argument("--headless", action="store_true", help="no browser: write a report")
    p.add_argument("--out", metavar="DIR", default="demo_out", help="report folder (headless)")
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
    p.add_argument("--recording", metavar="FILE", help="another landmark recording to replay")
    p.add_argument(
        "--show",
        metavar="FILE.toml",
        help="fly a keyframed show file (or a bundled show's name, e.g. ring-star-heart) as the "
        "formation, moved, turned and scaled by the scripted hand (docs/show-files.md)",
    )
    p.add_argument(
        "--record-script", metavar="OUT", help="re-make the demo recording into OUT and exit"
    )
    add_screen_arguments(p)
    add_backend_arguments(p)
    add_record_arguments(p, "also record the whole session to this MCAP file (docs/recordings.md)")
    p.set_defaults(func=_run)


def add_screen_arguments(p: argparse.ArgumentParser) -> None:
    """``--model`` (``gestures.model``), and ``--host`` and ``--token`` of the operator screen
    (``ui.host``, ``ui.token``)."""
    p.add_argument(
        "--model",
        metavar="FILE",
        help="gesture model, e.g. a personal one from `swarmpaint calibrate` "
        "(default: gestures.model, or the shipped one)",
    )
    p.add_argument(
        "--host",
        help="address to serve the operator screen on (default: ui.host, 127.0.0.1); "
        "0.0.0.0 lets a tablet on your network open it and needs --token",
    )
    p.add_argument(
        "--token",
        help="access token of the operator screen: 16+ of A-Z a-z 0-9 - _ . ~, or 'auto' to "
        "generate one and print it in the URL (default: ui.token)",
    )


def add_backend_arguments(p: argparse.ArgumentParser, choose: bool = True) -> None:
    """``--backend`` (``vehicle.backend``; unless ``choose`` is False) and ``--uris``
    (``crazyflie.uris``)."""
    if choose:
        p.add_argument(
            "--backend",
            choices=("simulator", "crazyflie", "bus"),
            help="what flies: the simulator, Crazyflies, or the drones of `swarmpaint node` "
            "processes on the bus (default: vehicle.backend, the simulator)",
        )
        add_bus_arguments(p)
    p.add_argument(
        "--uris",
        nargs="+",
        metavar="URI",
        help="Crazyflie URIs, one per drone, e.g. radio://0/80/2M/E7E7E7E701 or "
        "udp://127.0.0.1:19850 (crazyflie.uris); implies --backend crazyflie",
    )


def add_bus_arguments(p: argparse.ArgumentParser) -> None:
    """``--endpoint`` (``bus.endpoint``) and ``--swarm`` (``bus.swarm``)."""
    p.add_argument(
        "--endpoint",
        metavar="ENDPOINT",
        help="the bus's Zenoh endpoint, e.g. tcp/192.168.1.5:7447 (default: bus.endpoint, "
        "tcp/127.0.0.1:7447)",
    )
    p.add_argument("--swarm", metavar="NAME", help="swarm name on the bus (default: bus.swarm)")


def _apply_backend(cfg: config.Config, args: argparse.Namespace) -> config.Config:
    """``--backend``, ``--uris``, ``--endpoint`` and ``--swarm`` applied; with Crazyflies, one
    drone per URI."""
    bus = {k: getattr(args, k) for k in ("endpoint", "swarm") if getattr(args, k, None)}
    if bus:
        cfg = cfg.replace("bus", **bus)
    if getattr(args, "uris", None):
        cfg = cfg.replace("crazyflie", uris=list(args.uris))
        cfg = cfg.replace("vehicle", backend=getattr(args, "backend", None) or "crazyflie")
    elif getattr(args, "backend", None):
        cfg = cfg.replace("vehicle", backend=args.backend)
    if cfg.vehicle.backend != "crazyflie":
        return cfg
    uris = cfg.crazyflie.uris
    if not uris:
        raise ConfigError(
            "--backend crazyflie needs the drones' URIs: --uris URI ... or [crazyflie] uris "
            "(swarmpaint crazyflie scan lists the Crazyflies in reach)"
        )
    drones = getattr(args, "drones", None)
    if drones is not None and drones != len(uris):
        raise ConfigError(f"--drones {drones} but {len(uris)} Crazyflie URIs: one drone per URI")
    return cfg.replace("swarm", n_drones=len(uris))


def load_config(args: argparse.Namespace) -> config.Config:
    """The configuration of ``--config`` with ``--drones``, ``--backend``, ``--uris``,
    ``--model``, ``--host`` and ``--token`` applied."""
    cfg = _apply_backend(config.load(args.config), args)
    if getattr(args, "model", None) is not None:
        cfg = cfg.replace("gestures", model=args.model)
    if getattr(args, "drones", None) is not None:
        cfg = cfg.replace("swarm", n_drones=args.drones)
    screen = {k: getattr(args, k) for k in ("host", "token") if getattr(args, k, None) is not None}
    if screen:
        cfg = cfg.replace("ui", **screen)
    return cfg


def _run(args: argparse.Namespace) -> int:
    # The pipeline (numpy, scipy, the web server) loads here, not when the parser is built.
    from swarmpaint.app.operator_runs import run_demo_headless, serve
    from swarmpaint.experiments.make_demo_recording import bundled_demo_path, write_demo
    from swarmpaint.perception.recording import read_recording

    if args.record_script:
        check_output_file(args.record_script, "recording")
        n = write_demo(args.record_script)
        print(f"wrote {n} frames to {args.record_script}")
        return 0
    cfg = load_config(args)
    if args.show:
        return _run_show(args, cfg)
    recording = args.recording or bundled_demo_path()
    check_mcap_output(args.record, recording)
    live = live_options(args)
    if args.headless:
        check_output_dir(args.out, "report folder")
        report = run_demo_headless(
            cfg, recording, args.out, record=args.record, live=live, announce=print
        )
        print(json.dumps({k: report[k] for k in _SUMMARY}, indent=2))
        print(f"report: {args.out}/report.json, plots: {', '.join(report['plots'])}")
        return 0 if _ok(report, args.recording is None) else 1
    _, frames = read_recording(recording, cfg.recording)
    port = cfg.ui.port if args.port is None else args.port
    return serve(
        cfg,
        port,
        not args.no_browser,
        frames=frames,
        announce=print,
        record=args.record,
        live=live,
    )


def _run_show(args: argparse.Namespace, cfg: config.Config) -> int:
    """``demo --show``: the show validated, then flown through the hand pipeline."""
    from pathlib import Path

    from swarmpaint.app.operator_runs import run_demo_headless, serve
    from swarmpaint.app.show_runs import load_checked_show, show_demo_script, show_fleet_factory
    from swarmpaint.experiments.make_demo_recording import render
    from swarmpaint.perception.recording import read_recording, write_recording
    from swarmpaint.swarm.shows import show_path

    plan, cfg = load_checked_show(show_path(args.show), cfg, cfg.swarm.n_drones)
    check_mcap_output(args.record, args.recording)
    factory = show_fleet_factory(plan)
    if args.recording:
        _, frames = read_recording(args.recording, cfg.recording)
    else:
        frames = render(show_demo_script(plan, cfg))
    if not args.headless:
        port = cfg.ui.port if args.port is None else args.port
        return serve(
            cfg,
            port,
            not args.no_browser,
            frames=frames,
            announce=print,
            record=args.record,
            live=live_options(args),
            fleet_factory=factory,
        )
    out = Path(check_output_dir(args.out, "report folder"))
    recording = out / "show_session.jsonl.gz"
    write_recording(recording, frames, {"source": "synthetic", "show": plan.show.name})
    report = run_demo_headless(
        cfg,
        recording,
        out,
        record=args.record,
        live=live_options(args),
        announce=print,
        fleet_factory=factory,
    )
    print(json.dumps({k: report[k] for k in _SUMMARY}, indent=2))
    print(f"report: {out}/report.json, plots: {', '.join(report['plots'])}")
    safe = not (report["separation_violations"] or report["geofence_violations"])
    flown = {"take_off", "formation", "hand_control", "land"} <= set(report["phases_completed"])
    return 0 if safe and (flown or args.recording) else 1


_SUMMARY = (
    "command_names",
    "phases_completed",
    "min_separation_m",
    "separation_violations",
    "geofence_violations",
    "mean_tracking_error_m",
)


def _ok(report: dict[str, Any], scripted: bool) -> bool:
    """No violation; for the bundled demo also every phase done with the scripted commands.

    A recording of someone's own session may do anything the operator did, so only safety
    decides its exit status.
    """
    from swarmpaint.experiments.make_demo_recording import DEMO_COMMANDS

    if report["separation_violations"] or report["geofence_violations"]:
        return False
    phases = {"take_off", "draw", "fly_path", "formation", "hand_control", "land"}
    return not scripted or (
        set(report["phases_completed"]) >= phases and report["command_names"] == list(DEMO_COMMANDS)
    )
