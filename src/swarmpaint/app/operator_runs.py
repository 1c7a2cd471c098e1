"""Demo and live runs of the whole pipeline, and the demo's report (issue 4, paper III.A).

- :func:`run_demo_headless`: the bundled hand recording through the real pipeline into the
  simulator as fast as the CPU allows; :func:`demo_report` sums it up for ``report.json``.
- :func:`serve`: the same loop at wall-clock pace with the operator screen (demo or webcam).

Report definitions (beyond :func:`swarmpaint.experiments.report.summarize`):

- ``commands``: every command the session executed, in order (time, name, source, mode);
- ``phases_completed``: ``take_off`` (the swarm reached its hover), ``draw`` (a path was drawn
  and sent), ``fly_path`` (a path was flown to its end), ``formation`` (a commanded formation was
  reached), ``hand_control`` (while following the hand the formation centre moved >= 0.2 m, its
  rotation changed >= 0.2 rad and its spacing >= 0.1 m), ``land`` (every drone down after a land);
- ``mean_tracking_error_m``: mean distance from the swarm's centroid to the *drawn* path (the
  strokes mapped to metres by Eq. 1) while the path clock runs; ``mean_slot_error_m`` is each
  drone's distance to its own commanded slot on the processed path.
"""

from __future__ import annotations

import logging
import math
import threading
import webbrowser
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from swarmpaint.app.backends import make_backend
from swarmpaint.app.runtime import (
    FrameDrops,
    Publisher,
    RunResult,
    Runtime,
    ScheduledFrames,
    ThreadedFrames,
    summary_line,
)
from swarmpaint.app.ticks import TickListener
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.experiments.plots import write_plots
from swarmpaint.experiments.report import MissionStats, summarize, write_report
from swarmpaint.gestures.classifier import load_configured
from swarmpaint.perception.recording import RecordingWriter, read_recording
from swarmpaint.perception.types import Frame
from swarmpaint.session import Mode
from swarmpaint.signals import stop_on_signals
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.trajectory.processing import resample_uniform, screen_to_world
from swarmpaint.vehicles.clock import Clock, SimClock, WallClock

if TYPE_CHECKING:
    from swarmpaint.app.recordings.writer import LiveOptions

log = logging.getLogger(__name__)

LEAD_IN_S = 0.5
"""Loop time before the recording's first frame [s]."""
SETTLE_S = 1.0
"""Loop time after the recording ends and the swarm is down [s]."""


def make_fleet(cfg: Config) -> Fleet:
    """A fleet of ``cfg.swarm.n_drones`` drones of ``vehicle.backend`` (not opened yet), or, for an
    operator on the bus (``bus.operator``), the flight process's fleet."""
    if cfg.bus.operator:
        from swarmpaint.bus.remote import RemoteFleet  # loads zenoh

        return RemoteFleet(cfg)  # type: ignore[return-value]  # the same calls as Fleet
    return Fleet(make_backend(cfg), cfg)


def run_recording(
    cfg: Config,
    frames: list[Frame],
    clock: Clock,
    publisher: Publisher | None = None,
    keep_running: bool = False,
    listeners: Sequence[TickListener] = (),
    fleet_factory: Callable[[Config], Fleet] = make_fleet,
) -> RunResult:
    """Replay ``frames`` through the pipeline; stop when done (or never, ``keep_running``).

    ``listeners`` get every tick (the ``--record`` / ``--foxglove`` writer); ``fleet_factory``
    makes the fleet (a show's fleet for ``demo --show``)."""
    feed = ScheduledFrames(frames, start_s=LEAD_IN_S)
    with fleet_factory(cfg) as fleet:
        runtime = Runtime(cfg, fleet, feed, clock, publisher=publisher, listeners=listeners)
        until = None if keep_running else _finished(feed)
        limit = None if keep_running else feed.end_s + 120.0
        return runtime.run(until=until, max_duration_s=limit)


def _finished(feed: ScheduledFrames) -> Callable[[Runtime], bool]:
    def done(rt: Runtime) -> bool:
        landed = rt.session is not None and rt.session.mode == Mode.LANDED
        return feed.exhausted and landed and rt.t_s >= feed.end_s + SETTLE_S

    return done


def run_demo_headless(
    cfg: Config,
    recording: str | Path,
    out_dir: str | Path,
    *,
    record: str | Path | None = None,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] = log.info,
    fleet_factory: Callable[[Config], Fleet] = make_fleet,
) -> dict[str, Any]:
    """The demo without a browser: writes ``out_dir/report.json`` and PNG plots; returns the report.

    ``record``: also write the session to this MCAP file; ``live``: serve it to Foxglove;
    ``fleet_factory`` as for :func:`run_recording`.
    """
    from swarmpaint.app.recordings.recorder import recording_listeners

    load_configured(cfg.gestures)  # a bad model is one line before the fleet starts
    meta, frames = read_recording(recording, cfg.recording)
    run_meta = {"source": "demo", "recording": str(recording), "recording_meta": meta}
    with stop_on_signals(), recording_listeners(cfg, record, live, run_meta, announce) as tell:
        result = run_recording(cfg, frames, SimClock(), listeners=tell, fleet_factory=fleet_factory)
    report = demo_report(result, cfg, meta)
    out = Path(out_dir)
    mission = result.recorder.finish()
    report["plots"] = [p.name for p in write_plots(mission, out, cfg.swarm.r0_m)]
    write_report(out / "report.json", report)
    return report


def demo_report(result: RunResult, cfg: Config, meta: dict[str, Any]) -> dict[str, Any]:
    """The figures of one run (module docstring)."""
    record = result.recorder.finish()
    base = summarize(record)
    centroids = np.array(
        [
            p[a].mean(axis=0) if a.any() else p.mean(axis=0)
            for p, a in zip(record.positions_m, record.airborne, strict=True)
        ]
    )
    drawn = _drawn_path_m(result, cfg)
    path_error = _distance_to_path(centroids[record.tracking], drawn)
    return {
        "recording": {"source": meta.get("source"), "description": meta.get("description")},
        "frames": result.frames,
        "drones": base["drones"],
        "duration_s": base["duration_s"],
        "commands": [
            {"t_s": round(c.t_s, 3), "name": c.name, "source": c.source, "mode": str(c.mode)}
            for c in result.commands
        ],
        "command_names": [c.name for c in result.commands],
        "commands_total": result.session.commands_total,  # the lists keep the latest 256
        "phases_completed": _phases(result, record.stats),
        "min_separation_m": base["min_separation_m"],
        "safety_distance_m": base["safety_distance_m"],
        "separation_violations": base["separation_violations"],
        "geofence_violations": base["geofence_violations"],
        "mean_tracking_error_m": _round(
            float(np.mean(path_error)) if path_error.size else math.nan
        ),
        "max_tracking_error_m": _round(float(np.max(path_error)) if path_error.size else math.nan),
        "mean_slot_error_m": base["mean_tracking_error_m"],
        "formation_motion": _formation_motion(result),
        "zone_size_m": base["zone_size_m"],
        "dropped_frames": result.dropped_frames,
        "stopped_by": result.stopped_by,
    }


def _round(value: float) -> float | None:
    return round(value, 4) if math.isfinite(value) else None


def _drawn_path_m(result: RunResult, cfg: Config) -> npt.NDArray[np.float64]:
    strokes = result.session.path.strokes
    if strokes:
        px = np.concatenate(strokes)
        world = screen_to_world(px, None, cfg.screen, cfg.zone)
        return resample_uniform(world, 0.01)
    processed = result.session.processed_path
    return np.zeros((0, 3)) if processed is None else processed.points_m


def _distance_to_path(
    points_m: npt.NDArray[np.float64], path_m: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    if len(points_m) == 0 or len(path_m) == 0:
        return np.zeros(0)
    distances, _ = cKDTree(path_m).query(points_m)
    return np.asarray(distances, dtype=float)


def _formation_motion(result: RunResult) -> dict[str, float | None]:
    motion = result.formation_motion
    if not motion.ticks:
        return {"center_travel_m": None, "rotation_range_rad": None, "spacing_range_m": None}
    return {
        "center_travel_m": round(motion.center_travel_m, 3),
        "rotation_range_rad": round(motion.rotation_rad.span, 3),
        "spacing_range_m": round(motion.spacing_m.span, 3),
    }


def _phases(result: RunResult, stats: MissionStats) -> list[str]:
    names = [c.name for c in result.commands]
    session = result.session
    motion = _formation_motion(result)
    checks = {
        "take_off": "take_off" in names and "hovering" in stats.phases_seen,
        "draw": "pen_down" in names and session.processed_path is not None,
        "fly_path": session.paths_flown >= 1,
        "formation": session.formations_reached >= 1,
        "hand_control": (motion["center_travel_m"] or 0.0) >= 0.2
        and (motion["rotation_range_rad"] or 0.0) >= 0.2
        and (motion["spacing_range_m"] or 0.0) >= 0.1,
        "land": "land" in names and stats.last_phase == "landed",
    }
    return [name for name, ok in checks.items() if ok]


def serve(
    cfg: Config,
    port: int,
    open_browser: bool,
    frames: list[Frame] | None = None,
    camera_index: int | str | None = None,
    *,
    announce: Callable[[str], None],
    record: str | Path | None = None,
    live: LiveOptions | None = None,
    fleet_factory: Callable[[Config], Fleet] = make_fleet,
) -> int:
    """Run at wall-clock pace with the operator screen until interrupted (Ctrl-C, SIGTERM, SIGHUP).

    ``frames``: replay a recording (the demo); else ``camera_index``: the live webcam. Without
    a camera the page still offers mouse drawing and the buttons. ``announce`` tells the user
    the page's address, camera problems and, once the fleet has landed, how the run went (the
    commands pass ``print``). ``record``: save the live session's landmark stream (every tracked
    frame, no images) to this recording file; a ``.mcap`` name records the whole session
    instead (:mod:`swarmpaint.app.recordings`). ``live`` serves the session to Foxglove.
    ``camera_index`` may also be a video file's path. ``fleet_factory`` makes the fleet of a
    replayed recording (:func:`run_recording`).
    """
    from swarmpaint.app.recordings.recorder import recording_listeners
    from swarmpaint.ui.server import OperatorServer

    preflight(cfg)
    mcap = record if record is not None and is_mcap(record) else None
    landmarks = None if mcap is not None else record
    meta = (
        {"source": "demo"} if frames is not None else {"source": "camera", "camera": camera_index}
    )
    with (
        stop_on_signals(),
        OperatorServer(cfg.ui.host, port, cfg.ui.token) as server,
        recording_listeners(cfg, mcap, live, meta, announce) as tell,
    ):
        for line in server.announcement():
            announce(line)
        if open_browser:
            webbrowser.open(server.url)
        clock = WallClock()
        if frames is not None:
            result = run_recording(
                cfg,
                frames,
                clock,
                publisher=server,
                keep_running=True,
                listeners=tell,
                fleet_factory=fleet_factory,
            )
        else:
            result = _serve_camera(cfg, camera_index or 0, clock, server, announce, landmarks, tell)
        announce(summary_line(result))
    return 0


def is_mcap(path: str | Path) -> bool:
    """True when ``path`` names an MCAP session recording (``.mcap``), not a landmark one."""
    return Path(path).suffix.lower() == ".mcap"


def preflight(cfg: Config) -> None:
    """Open and close the simulated fleet once, so that a swarm it refuses (drones that do not
    fit on the floor, a start layout closer than the safety distance) fails with its reason
    before the operator screen is served, not after its address was printed. An operator on
    the bus only joins and leaves: the check does not command a swarm that is flying. The
    gesture model is read first, so that a bad one is named before any drone is touched."""
    load_configured(cfg.gestures)
    if cfg.bus.operator:
        from swarmpaint.bus.remote import RemoteFleet

        remote = RemoteFleet(cfg)
        remote.open()
        remote.close(land=False)
        return
    with make_fleet(cfg):
        pass


def _serve_camera(
    cfg: Config,
    index: int | str,
    clock: WallClock,
    server: Publisher,
    announce: Callable[[str], None],
    record: str | Path | None = None,
    listeners: Sequence[TickListener] = (),
) -> RunResult:
    writer = None
    if record is not None:
        writer = RecordingWriter(record, live_recording_meta(cfg, index)).open()
    drops = FrameDrops()
    feed = ThreadedFrames(
        camera_producer(
            cfg, index, clock, record=None if writer is None else writer.write, drops=drops
        )
    )
    feed.open()
    reported: list[str] = []

    def warning() -> str | None:
        if feed.error is None:
            return None
        text = f"camera: {feed.error} (draw with the mouse on the camera view)"
        if not reported:
            reported.append(text)
            announce(text)
        return text

    try:
        with make_fleet(cfg) as fleet:
            runtime = Runtime(
                cfg,
                fleet,
                feed,
                clock,
                publisher=server,
                camera_warning=warning,
                drops=drops,
                listeners=listeners,
            )
            result = runtime.run()
    finally:
        feed.close()
        if writer is not None:
            writer.close()
            announce(f"recorded {writer.count} frames to {writer.path}")
    return result


def live_recording_meta(cfg: Config, index: int | str) -> dict[str, Any]:
    """The ``meta`` of a live session's recording (the frame count is not known up front)."""
    return {
        "source": "camera",
        "description": f"live session from camera {index}",
        "camera_index": index,
        "mirror": cfg.gestures.mirror,
        "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def camera_producer(
    cfg: Config,
    index: int | str,
    clock: Clock,
    *,
    record: Callable[[Frame], None] | None = None,
    capture_factory: Callable[[int], Any] | None = None,
    model_path: str | Path | None = None,
    drops: FrameDrops | None = None,
) -> Callable[[threading.Event, Callable[[Frame], None]], None]:
    """The live frame producer: webcam -> MediaPipe hand tracker, stamped on ``clock``.

    ``index`` is a webcam index, or a video file's path played as the camera (its end is a lost
    camera). ``record`` receives every tracked frame before the loop does (the ``--record``
    writer); an image the tracker refuses (:class:`InputDataError`) is dropped into ``drops``
    and the stream goes on. ``capture_factory`` (an OpenCV capture by default) and
    ``model_path`` are for tests.
    """
    drops = drops or FrameDrops()

    def produce(stop: threading.Event, put: Callable[[Frame], None]) -> None:
        from swarmpaint.perception.landmarker import HandTracker

        count = 0
        with (
            _camera(cfg, index, clock, capture_factory) as camera,
            HandTracker(model_path, mirror=cfg.gestures.mirror) as tracker,
        ):
            for _, image in camera:
                if stop.is_set():
                    return
                t_s = clock.now_s()
                try:
                    frame = tracker.detect(image, t_s)
                except InputDataError as exc:
                    drops.drop(t_s, exc)
                    continue
                if record is not None:
                    record(frame)
                put(frame)
                count += 1
        if isinstance(index, str):
            raise DeviceError(f"video {index} ended after {count} frames")

    return produce


def _camera(
    cfg: Config, index: int | str, clock: Clock, capture_factory: Callable[[int], Any] | None
) -> Any:
    """The image source of ``index``: a webcam (by number) or a video file (by path)."""
    import cv2

    from swarmpaint.perception.sources import CameraSource, VideoSource

    if isinstance(index, str):
        return VideoSource(index)
    size_px = (cfg.screen.width_px, cfg.screen.height_px)
    return CameraSource(index, *size_px, clock.now_s, capture_factory or cv2.VideoCapture)
