"""``swarmpaint replay``: re-run a recorded session, play its fleet back, or convert a recording.

``swarmpaint replay FILE.mcap`` re-runs the session from its hand observations through the
current classifier, session and simulated fleet on the operator screen (``--speed`` times real
time), then says whether the commands and fleet phases match the recording's and prints both
lists' differences; ``--headless --out DIR`` does it as fast as the CPU allows and writes
``DIR/report.json`` and plots. ``--fleet-only`` plays the recorded fleet state back to the
operator screen instead. A landmark recording (``.jsonl`` / ``.jsonl.gz``) re-runs as the demo
runs it; ``--convert IN.jsonl.gz --out OUT.mcap`` writes it as an MCAP recording. Exit status:
0, or 1 when the re-run's commands differ from the recording's (2 for bad input).

Also the ``--record`` and ``--foxglove`` arguments of ``demo`` and ``run``
(:func:`add_record_arguments`).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from contextlib import AbstractContextManager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from swarmpaint.config import number_type
from swarmpaint.errors import InputDataError
from swarmpaint.files import check_input_file, check_output_dir, check_output_file

if TYPE_CHECKING:  # the pipeline loads only when a command runs
    from swarmpaint.app.recordings.reader import SessionRecording
    from swarmpaint.app.recordings.replay import Comparison, Rerun
    from swarmpaint.app.recordings.writer import LiveOptions
    from swarmpaint.app.ticks import TickListener
    from swarmpaint.config import Config
    from swarmpaint.ui.server import OperatorServer

DEFAULT_FOXGLOVE_PORT = 8766


def register(sub: Any) -> None:
    """Add the ``replay`` sub-command."""
    p = sub.add_parser("replay", help="re-run or play back a recorded session (MCAP)")
    p.add_argument("file", metavar="FILE", help="session recording (.mcap) or landmark recording")
    p.add_argument(
        "--speed",
        type=number_type(float, 0.01, 1000.0),
        default=1.0,
        metavar="X",
        help="times real time on the operator screen (default 1)",
    )
    p.add_argument("--headless", action="store_true", help="no browser: re-run, write a report")
    p.add_argument(
        "--out",
        metavar="DIR|FILE",
        help="report folder (--headless, default replay_out) or the MCAP file (--convert)",
    )
    p.add_argument(
        "--fleet-only", action="store_true", help="play the recorded fleet state back, no re-run"
    )
    p.add_argument(
        "--convert", action="store_true", help="write the landmark recording FILE as --out OUT.mcap"
    )
    p.add_argument("--model", metavar="FILE", help="gesture model for the re-run (a new one)")
    p.add_argument(
        "--port", type=number_type(int, 0, 65535), help="HTTP port (default: ui.port of the config)"
    )
    p.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    add_record_arguments(p, "record the re-run to this MCAP file")
    p.set_defaults(func=_run)


def add_record_arguments(p: argparse.ArgumentParser, record_help: str | None) -> None:
    """``--record FILE.mcap`` (unless ``record_help`` is None), ``--foxglove``, ``--foxglove-port``."""
    if record_help is not None:
        p.add_argument("--record", metavar="FILE.mcap", help=record_help)
    p.add_argument(
        "--foxglove",
        action="store_true",
        help="serve the session live to Foxglove (WebSocket on 127.0.0.1)",
    )
    p.add_argument(
        "--foxglove-port",
        type=number_type(int, 0, 65535),
        default=DEFAULT_FOXGLOVE_PORT,
        metavar="PORT",
        help=f"port of the Foxglove server (default {DEFAULT_FOXGLOVE_PORT}; 0: any free one)",
    )


def live_options(args: argparse.Namespace) -> LiveOptions | None:
    """The :class:`~swarmpaint.app.recordings.writer.LiveOptions` of ``--foxglove``, or None."""
    if not getattr(args, "foxglove", False):
        return None
    from swarmpaint.app.recordings.writer import LiveOptions

    return LiveOptions(port=args.foxglove_port)


def check_mcap_output(
    path: str | None, source: str | Path | None = None, flag: str = "--record"
) -> None:
    """``flag`` (``--record`` of a whole session) must name a ``.mcap`` file that can be written,
    and not the ``source`` recording it is made from."""
    if path is None:
        return
    if Path(path).suffix.lower() != ".mcap":
        raise InputDataError(f"{flag} {path}: a session recording is an MCAP file: name it .mcap")
    check_output_file(path, "recording", inputs=(source,))


def _run(args: argparse.Namespace) -> int:
    from swarmpaint import config

    check_input_file(args.file, "recording")
    if args.convert:
        return _convert(args, config.Config())
    if args.fleet_only and args.headless:
        raise InputDataError(
            "--fleet-only plays the recorded fleet to the operator screen: leave out --headless"
        )
    check_mcap_output(args.record, args.file)
    recording = _load(args.file)
    if args.fleet_only:
        return _play_fleet(args, recording)
    from swarmpaint.app.recordings.messages import TOPIC_FLEET, TOPIC_HANDS

    if not recording.of(TOPIC_HANDS):
        fleet_only = (
            " (a `swarmpaint record` file holds the fleet alone): play it with --fleet-only"
        )
        raise InputDataError(
            f"{args.file} holds no hand frames to re-run"
            + (fleet_only if recording.of(TOPIC_FLEET) else "")
        )
    if args.headless:
        check_output_dir(args.out or "replay_out", "report folder")
    return _rerun(args, recording)


def _load(path: str) -> SessionRecording:
    """An MCAP recording (by its content, so a crash's ``NAME.mcap.partial`` reads too), else a
    landmark recording."""
    from swarmpaint import config
    from swarmpaint.app.operator_runs import is_mcap
    from swarmpaint.app.recordings.reader import MCAP_MAGIC, read_session
    from swarmpaint.app.recordings.replay import from_landmarks

    with Path(path).open("rb") as fh:
        mcap = fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC or is_mcap(path)
    recording = read_session(path) if mcap else from_landmarks(path, config.Config())
    print(recording.describe())
    return recording


def _convert(args: argparse.Namespace, cfg: Config) -> int:
    from swarmpaint.app.recordings.replay import convert

    if args.out is None:
        raise InputDataError("--convert needs --out OUT.mcap")
    check_mcap_output(args.out, args.file, "--out")
    recording = convert(args.file, args.out, cfg)
    print(f"wrote {len(recording.messages['/swarmpaint/hands'])} hand frames to {args.out}")
    return 0


def _rerun(args: argparse.Namespace, recording: SessionRecording) -> int:
    from swarmpaint.app.recordings.recorder import recording_listeners
    from swarmpaint.app.recordings.replay import compare, replay_config

    cfg = replay_config(recording, args.model)
    meta = {"source": "replay", "recording": str(recording.path), "recording_meta": recording.meta}
    with recording_listeners(cfg, args.record, live_options(args), meta, print) as tell:
        if args.headless:
            run = _headless(recording, cfg, tuple(tell))
        else:
            run = _on_screen(args, recording, cfg, tuple(tell))
    comparison = compare(recording, run)
    if run.actions_left_out:
        print(f"{run.actions_left_out} calibration action(s) not re-run: commands after may differ")
    for line in comparison.lines():
        print(line)
    if args.headless:
        _write_report(args.out or "replay_out", recording, cfg, run, comparison)
    return 0 if comparison.commands_match or not comparison.comparable else 1


def _headless(
    recording: SessionRecording, cfg: Config, listeners: tuple[TickListener, ...]
) -> Rerun:
    from swarmpaint.app.recordings.replay import rerun
    from swarmpaint.signals import stop_on_signals
    from swarmpaint.vehicles.clock import SimClock

    with stop_on_signals():
        return rerun(recording, cfg, SimClock(), listeners=listeners)


def _on_screen(
    args: argparse.Namespace,
    recording: SessionRecording,
    cfg: Config,
    listeners: tuple[TickListener, ...],
) -> Rerun:
    from swarmpaint.app.recordings.replay import ScaledClock, rerun

    with _screen(args, cfg) as server:
        return rerun(recording, cfg, ScaledClock(args.speed), screen=server, listeners=listeners)


def _screen(args: argparse.Namespace, cfg: Config) -> AbstractContextManager[OperatorServer]:
    """The operator screen, started and announced (a context manager)."""
    import contextlib
    import webbrowser

    from swarmpaint.signals import stop_on_signals
    from swarmpaint.ui.server import OperatorServer

    @contextlib.contextmanager
    def screen() -> Iterator[OperatorServer]:
        port = cfg.ui.port if args.port is None else args.port
        with stop_on_signals(), OperatorServer(cfg.ui.host, port, cfg.ui.token) as server:
            for line in server.announcement():
                print(line)
            if not args.no_browser:
                webbrowser.open(server.url)
            yield server

    return screen()


def _play_fleet(args: argparse.Namespace, recording: SessionRecording) -> int:
    from swarmpaint.app.recordings.messages import TOPIC_FLEET
    from swarmpaint.app.recordings.replay import ScaledClock, play_fleet

    if not recording.of(TOPIC_FLEET):
        raise InputDataError(
            f"{recording.path} holds no fleet state to play back (a converted landmark "
            "recording?): re-run it without --fleet-only"
        )
    with _screen(args, recording.config) as server:
        try:
            shown = play_fleet(recording, server, ScaledClock(args.speed))
        except KeyboardInterrupt:
            print("playback stopped")
            return 0
    total = len(recording.of(TOPIC_FLEET))
    print(f"played {shown} of {total} fleet states (20 a second at most) at {args.speed:g} x")
    return 0


def _write_report(
    out: str, recording: SessionRecording, cfg: Config, run: Rerun, comparison: Comparison
) -> None:
    from swarmpaint.app.operator_runs import demo_report
    from swarmpaint.experiments.plots import write_plots
    from swarmpaint.experiments.report import write_report

    report = demo_report(run.result, cfg, recording.meta)
    report["replay"] = {
        "recording": str(recording.path),
        "truncated": recording.truncated,
        "recording_end_s": recording.end_s,
        **comparison.as_dict(),
    }
    folder = Path(out)
    report["plots"] = [
        p.name for p in write_plots(run.result.recorder.finish(), folder, cfg.swarm.r0_m)
    ]
    write_report(folder / "report.json", report)
    print(json.dumps({k: report["replay"][k] for k in ("commands_match", "phases_match")}))
    print(f"report: {folder}/report.json")
