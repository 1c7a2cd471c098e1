"""The run loop: frames -> classifier -> stabilizer -> operator session -> fleet, and the UI.

Paper III.A / Fig. 1 (the ROS graph of gesture recognition, trajectory planning, swarm control
and simulation), here one loop ticking at ``swarm.control_rate_hz``. Each tick:

1. take the frames that arrived (a live tracker thread, or a landmark recording replayed on its
   own timestamps); for each, pick the operator's hand (largest palm), classify it with the
   shipped gesture model, feed the stabilizer, and compute the hand pose;
2. update the :class:`~swarmpaint.session.OperatorSession` (or, between frames, only advance its
   clock so fleet-driven mode changes and the hand-lost timeout still happen);
3. apply the operator screen's actions (buttons, keys, mouse paths, Calibrate: while a
   calibration records the operator's gestures, frames feed it and not the session, so no
   gesture commands the swarm; an accepted model is swapped in at the start of a tick, see
   :mod:`swarmpaint.app.live_calibration`);
4. step the fleet (controller + vehicle backend) by one control period;
5. publish a snapshot to the operator screen at ``publish_hz``;
6. hand a :class:`~swarmpaint.app.ticks.TickRecord` of the tick (frames consumed, gesture
   outputs, actions, command outcomes, fleet state) to every listener (``--record``,
   ``--foxglove``: :mod:`swarmpaint.app.recordings`).

Time comes from an injected clock (:mod:`swarmpaint.vehicles.clock`): ``SimClock`` runs as fast
as the CPU allows (tests, ``--headless``), ``WallClock`` follows real time (live runs).

Robustness (a live run goes on for hours and must end cleanly):

- a frame whose processing raises :class:`~swarmpaint.errors.InputDataError` (a degenerate or
  non-finite hand, a sample the drawn path refuses) is dropped and counted in
  :class:`FrameDrops`, which warns at most once per :data:`DROP_LOG_S` of loop time; the run goes
  on, and :attr:`RunResult.dropped_frames` and the snapshot's ``status.dropped_frames`` show
  the count;
- everything kept for the report is of bounded size: the mission recorder's running figures and
  plot trace, the session's latest commands, the formation's running ranges;
- SIGINT, SIGTERM and SIGHUP (under :func:`~swarmpaint.signals.stop_on_signals`) end
  :meth:`Runtime.run` at once, with :attr:`RunResult.stopped_by` set, except that a tick being
  written to the listeners and the report is written whole first; the caller then lands the fleet and closes its
  files as after any run.
"""

from __future__ import annotations

import base64
import logging
import math
import queue
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from swarmpaint.app.live_calibration import LiveCalibration
from swarmpaint.app.ticks import CommandOutcome, GestureOutput, TickListener, TickRecord
from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.experiments.report import MissionRecorder, Running
from swarmpaint.gestures.classifier import GestureClassifier, classify, load_configured
from swarmpaint.gestures.pose import MIDDLE_MCP, WRIST, hand_pose
from swarmpaint.gestures.stabilizer import GestureStabilizer
from swarmpaint.gestures.types import COMMAND_GESTURES, command_gestures
from swarmpaint.perception.types import Frame, HandObservation
from swarmpaint.session import Command, Mode, OperatorSession
from swarmpaint.signals import Interrupted, signals_deferred
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.vehicles.clock import Clock

log = logging.getLogger(__name__)

DROP_LOG_S = 5.0
"""Dropped frames are logged at most once per this much loop time [s], with the count since."""
CAMERA_LOST_S = 1.0
"""No frame for this long counts as a lost camera (the failsafe's reason) [s]."""
LANDMARK_LIMIT = 10.0
"""Largest magnitude of a normalized landmark coordinate accepted (ten image sizes away)."""


class FrameFeed(Protocol):
    """Frames that have arrived by a given time."""

    def poll(self, t_s: float) -> list[Frame]:
        """Frames with timestamps up to ``t_s`` not returned before, oldest first."""
        ...

    @property
    def exhausted(self) -> bool:
        """True when no frame will ever come again."""
        ...


class ScheduledFrames:
    """A finite frame list (e.g. a landmark recording) released on its timestamps.

    Timestamps are shifted so that the first frame arrives at ``start_s``.
    """

    def __init__(self, frames: Sequence[Frame], start_s: float = 0.0) -> None:
        self.frames = frames
        self.start_s = start_s
        self._next = 0
        self._offset_s = start_s - (frames[0].timestamp_s if frames else 0.0)

    def poll(self, t_s: float) -> list[Frame]:
        """Frames due by ``t_s``, re-stamped on the loop's time axis."""
        out: list[Frame] = []
        while self._next < len(self.frames):
            frame = self.frames[self._next]
            due = frame.timestamp_s + self._offset_s
            if due > t_s + 1e-9:
                break
            out.append(_restamp(frame, due))
            self._next += 1
        return out

    @property
    def exhausted(self) -> bool:
        """True once every frame was returned."""
        return self._next >= len(self.frames)

    @property
    def end_s(self) -> float:
        """Loop time of the last frame."""
        return self.frames[-1].timestamp_s + self._offset_s if self.frames else self.start_s


def _restamp(frame: Frame, t_s: float) -> Frame:
    hands = tuple(replace(h, timestamp_s=t_s) for h in frame.hands)
    return replace(frame, timestamp_s=t_s, hands=hands)


class ThreadedFrames:
    """Frames produced by a background thread (camera + hand tracker), queued for the loop.

    ``produce(stop_event, put)`` runs in the thread and calls ``put(frame)`` per frame; when it
    returns or raises, the feed is exhausted and ``error`` holds the exception, if any.
    """

    def __init__(self, produce: Callable[[threading.Event, Callable[[Frame], None]], None]) -> None:
        self.produce = produce
        self.error: BaseException | None = None
        self._queue: queue.Queue[Frame] = queue.Queue(maxsize=8)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._done = threading.Event()

    def open(self) -> None:
        """Start the producer thread."""
        self._thread = threading.Thread(target=self._run, name="swarmpaint-frames", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Ask the producer to stop and wait for it briefly."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        try:
            self.produce(self._stop, self._put)
        except Exception as exc:  # reported through .error and the snapshot warnings
            self.error = exc
            log.warning("frame source stopped: %s", exc)
        finally:
            self._done.set()

    def _put(self, frame: Frame) -> None:
        if self._queue.full():
            self._queue.get_nowait()
        self._queue.put_nowait(frame)

    def poll(self, t_s: float) -> list[Frame]:
        """Every queued frame (the producer stamps them on the same clock)."""
        out: list[Frame] = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out

    @property
    def exhausted(self) -> bool:
        """True once the producer has stopped and its frames were taken."""
        return self._done.is_set() and self._queue.empty()


class FrameDrops:
    """Counts frames dropped for bad data and warns about them, rate-limited (thread-safe).

    The first drop is logged at once; later ones at most once per ``every_s`` seconds of the
    caller's clock, with the number dropped since the last line and the latest reason.
    """

    def __init__(self, every_s: float = DROP_LOG_S) -> None:
        self.every_s = every_s
        self.count = 0
        self._since = 0
        self._next_log_s = -math.inf
        self._lock = threading.Lock()

    def drop(self, t_s: float, error: InputDataError) -> None:
        """Count one dropped frame at time ``t_s`` [s] because of ``error``."""
        with self._lock:
            self.count += 1
            self._since += 1
            if t_s < self._next_log_s:
                return
            since, self._since, self._next_log_s = self._since, 0, t_s + self.every_s
        log.warning(
            "dropped %d frame(s) with bad hand data (latest: %s); the session goes on", since, error
        )


def check_hands(frame: Frame) -> None:
    """:class:`InputDataError` when a hand's landmarks are not finite or absurdly far off the image.

    Everything downstream (hand choice, features, pose, the formation it drives) then works on
    finite numbers of a sane size.
    """
    for hand in frame.hands:
        lm = np.asarray(hand.landmarks_norm, dtype=np.float64)
        if not np.all(np.isfinite(lm)):
            raise InputDataError(f"frame at {frame.timestamp_s} s: hand landmarks are not finite")
        if np.max(np.abs(lm), initial=0.0) > LANDMARK_LIMIT:
            raise InputDataError(
                f"frame at {frame.timestamp_s} s: hand landmarks lie more than {LANDMARK_LIMIT:g} "
                "image sizes off the image"
            )


@dataclass
class FormationMotion:
    """How far the hand moved, turned and spread the formation: running ranges, O(1) memory."""

    center_low_m: npt.NDArray[np.float64] = field(default_factory=lambda: np.full(3, np.inf))
    center_high_m: npt.NDArray[np.float64] = field(default_factory=lambda: np.full(3, -np.inf))
    spacing_m: Running = field(default_factory=Running)
    rotation_rad: Running = field(default_factory=Running)

    def add(self, center_m: npt.NDArray[np.float64], spacing_m: float, rotation_rad: float) -> None:
        """Take in one tick's formation pose."""
        self.center_low_m = np.minimum(self.center_low_m, center_m)
        self.center_high_m = np.maximum(self.center_high_m, center_m)
        self.spacing_m.add(spacing_m)
        self.rotation_rad.add(rotation_rad)

    @property
    def ticks(self) -> int:
        """Ticks in which the hand drove the formation."""
        return self.spacing_m.count

    @property
    def center_travel_m(self) -> float:
        """Diagonal of the box the centre moved in [m]; NaN if the hand never drove it."""
        return (
            float(np.linalg.norm(self.center_high_m - self.center_low_m))
            if self.ticks
            else math.nan
        )


class Publisher(Protocol):
    """The operator screen's side of the loop (:class:`swarmpaint.ui.server.OperatorServer`)."""

    def publish(self, snapshot: dict[str, Any]) -> None: ...
    def actions(self) -> list[dict[str, Any]]: ...


@dataclass
class RunResult:
    """What a run did: the latest commands in order, the fleet's figures, the final session."""

    commands: list[Command]
    """The latest commands (at most the session's ``COMMAND_HISTORY``), oldest first."""
    recorder: MissionRecorder
    session: OperatorSession
    duration_s: float
    frames: int
    formation_motion: FormationMotion = field(default_factory=FormationMotion)
    """Ranges of the formation pose while the hand drove it."""
    dropped_frames: int = 0
    """Frames dropped for bad hand data."""
    stopped_by: str | None = None
    """The signal that ended the run (``SIGINT``, ``SIGTERM``, ``SIGHUP``), if one did."""


def summary_line(result: RunResult) -> str:
    """One line on how a run went, for the end of a live run (its report)."""
    stats = result.recorder.stats
    how = f"stopped by {result.stopped_by}" if result.stopped_by else "finished"
    sep = stats.min_separation_m
    sep_text = f"min separation {sep:.2f} m, " if math.isfinite(sep) else ""
    n = result.session.commands_total
    return (
        f"{how} after {result.duration_s:.1f} s: {n} command{'' if n == 1 else 's'}, "
        f"{result.frames} frames ({result.dropped_frames} dropped for bad hand data), {sep_text}"
        f"{stats.separation_violations} separation and {stats.geofence_violations} geofence "
        "violations"
    )


def pick_hand(frame: Frame) -> HandObservation | None:
    """The operator's hand: the one with the largest palm (nearest the camera).

    Palm size as in :func:`~swarmpaint.gestures.pose.hand_pose`: wrist to middle-finger MCP.
    """
    if not frame.hands:
        return None
    px = np.stack([h.landmarks_px[:, :2] for h in frame.hands])
    sizes = np.linalg.norm(px[:, MIDDLE_MCP] - px[:, WRIST], axis=1)
    return frame.hands[int(np.argmax(sizes))]


def prioritised(actions: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A tick's operator actions in the order they are applied: emergency landings first, and of
    several mouse paths only the newest. Each mouse path replaces the one before it, and a long
    one takes up to a second to process: a page sending them in a burst held an emergency
    landing back for seconds."""
    paths = [i for i, a in enumerate(actions) if a.get("type") == "mouse_path"]
    older = set(paths[:-1])
    kept = [a for i, a in enumerate(actions) if i not in older]
    return sorted(kept, key=lambda a: a.get("type") != "emergency_land")


class Runtime:
    """One operator session over one fleet, fed by ``feed``, paced by ``clock``.

    ``model`` is the gesture classifier (default: the shipped one); ``publisher`` the operator
    screen (optional); ``camera_warning`` a function giving a warning to show (e.g. no camera);
    ``listeners`` get every tick's :class:`~swarmpaint.app.ticks.TickRecord`.
    """

    def __init__(
        self,
        cfg: Config,
        fleet: Fleet,
        feed: FrameFeed,
        clock: Clock,
        model: GestureClassifier | None = None,
        publisher: Publisher | None = None,
        publish_hz: float = 20.0,
        camera_warning: Callable[[], str | None] = lambda: None,
        drops: FrameDrops | None = None,
        listeners: Sequence[TickListener] = (),
    ) -> None:
        self.cfg = cfg
        self.fleet = fleet
        self.feed = feed
        self.clock = clock
        self.model = model
        self.publisher = publisher
        self.publish_hz = publish_hz
        self.camera_warning = camera_warning
        self.drops = drops or FrameDrops()
        """Frames dropped for bad data (shared with a frame producer that drops its own)."""
        self.session: OperatorSession | None = None
        self.last_frame: Frame | None = None
        """The latest camera frame, drawn on the operator screen."""
        self.t_s = 0.0
        """Loop time of the latest tick [s] (the clock's time axis)."""
        self.calibration: LiveCalibration | None = None
        """The operator screen's calibration, from its start until its panel is closed."""
        self.listeners = tuple(listeners)
        self._gesture_outputs: list[GestureOutput] = []

    def run(
        self,
        until: Callable[[Runtime], bool] | None = None,
        max_duration_s: float | None = None,
    ) -> RunResult:
        """Tick until ``until(self)`` is True or ``max_duration_s`` passes (None: forever).

        A KeyboardInterrupt (Ctrl-C, or a signal under
        :func:`~swarmpaint.signals.stop_on_signals`) ends the loop too; the result then names the
        signal in ``stopped_by``. One that comes before the first tick is recorded goes on up,
        as the command's "interrupted": there is no run to report.
        """
        self._start()
        assert self.session is not None
        k = 0
        stopped_by = None
        try:
            while max_duration_s is None or k * self._dt_s < max_duration_s:
                self.tick(self._t0_s + k * self._dt_s)
                k += 1
                self.clock.wait_until(self._t0_s + k * self._dt_s)
                if until is not None and until(self):
                    break
        except KeyboardInterrupt as exc:
            assert self.recorder is not None
            if self.recorder.retained_ticks == 0:
                raise
            stopped_by = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
            log.warning("%s: stopping the run loop", stopped_by)
        return RunResult(
            list(self.session.commands),
            self.recorder,
            self.session,
            k * self._dt_s,
            self._frames,
            self._formation_motion,
            self.drops.count,
            stopped_by,
        )

    def _start(self) -> None:
        self.model = self.model or load_configured(self.cfg.gestures)
        self.session = OperatorSession(self.cfg, self.fleet)
        self.stabilizer = GestureStabilizer(self.cfg.gestures)
        self.recorder = MissionRecorder(self.cfg.swarm.safety_distance_m, self.cfg.zone)
        self._dt_s = 1.0 / self.cfg.swarm.control_rate_hz
        self._t0_s = self.clock.now_s()
        self._last_frame_s = -math.inf
        self._pipeline_s = -math.inf
        self._next_publish_s = self._t0_s
        self._frames = 0
        self._formation_motion = FormationMotion()

    def tick(self, t_s: float) -> list[Command]:
        """One control period at loop time ``t_s`` (steps 1-5 of the module docstring)."""
        session = self.session
        assert session is not None
        fired: list[Command] = []
        self.t_s = t_s
        notice = session.notice
        self._gesture_outputs = []
        self._calibration_boundary(t_s)
        frames = self.feed.poll(t_s)
        for frame in frames:
            fired += self._take_frame(frame)
        session.camera_ok = t_s - self._last_frame_s < CAMERA_LOST_S
        if not frames:
            fired += self._between_frames(t_s)
        actions = [] if self.publisher is None else prioritised(self.publisher.actions())
        for action in actions:
            fired += self._apply(action)
        state = self.fleet.step(self._dt_s)
        with signals_deferred():  # the report and the recording both hold this tick, or neither
            if self.listeners:
                self._tell(
                    TickRecord(
                        t_s,
                        tuple(frames),
                        tuple(self._gesture_outputs),
                        tuple(actions),
                        self._outcomes(fired, notice),
                        state,
                        str(session.mode),
                    )
                )
            self.recorder.record(state)
            self._note_formation()
        if self.publisher is not None and t_s + 1e-9 >= self._next_publish_s:
            period = 1.0 / self.publish_hz
            self._next_publish_s = max(self._next_publish_s + period, t_s)
            self.publisher.publish(self.snapshot())
        return fired

    def _take_frame(self, frame: Frame) -> list[Command]:
        """One frame through the pipeline; dropped (and counted) when its data is bad."""
        self._frames += 1
        try:
            return self._on_frame(frame)
        except InputDataError as exc:
            self.drops.drop(frame.timestamp_s, exc)
            return []

    def _on_frame(self, frame: Frame) -> list[Command]:
        assert self.session is not None
        check_hands(frame)
        t_s = self._pipeline_time(frame.timestamp_s)
        obs = pick_hand(frame)
        if self._calibrating:
            return self._calibration_frame(frame, obs)
        estimate = None if obs is None else classify(obs, self.cfg.gestures, self.model)
        stable = self.stabilizer.update(estimate, t_s)
        if self.listeners:
            self._gesture_outputs.append(
                GestureOutput(
                    t_s,
                    str(estimate.gesture) if estimate is not None else "none",
                    float(estimate.confidence) if estimate is not None else 0.0,
                    str(stable.gesture),
                    float(stable.held_s),
                    obs is not None,
                )
            )
        screen = self.cfg.screen
        pose = None if obs is None else hand_pose(obs, screen.width_px, screen.height_px)
        self.last_frame = frame
        self._last_frame_s = t_s
        return self.session.update(stable, pose, t_s, raw=estimate)

    def _pipeline_time(self, t_s: float) -> float:
        """``t_s``, or the latest time the stabilizer and the session were given if later.

        A live frame is stamped when captured and reaches the loop after tracking; the loop may
        meanwhile have moved the hand-lost clock on to a tick's time. The late frame then counts
        at that time instead of going back in time (which the stabilizer refuses).
        """
        self._pipeline_s = max(self._pipeline_s, t_s)
        return self._pipeline_s

    def _between_frames(self, t_s: float) -> list[Command]:
        assert self.session is not None
        self._pipeline_time(t_s)
        if t_s - self._last_frame_s < self.cfg.gestures.hand_lost_s:
            return self.session.advance(t_s)
        if self.calibration is not None and self.calibration.recording:
            self.calibration.feed(t_s, None)
            return self.session.advance(t_s)
        stable = self.stabilizer.update(None, max(t_s, self._last_frame_s))
        return self.session.update(stable, None, t_s)

    def _outcomes(self, fired: list[Command], notice: Any) -> tuple[CommandOutcome, ...]:
        """This tick's executed commands, and the session's notice if a new one was raised."""
        assert self.session is not None
        out = [CommandOutcome(c.t_s, c.name, c.source, str(c.mode), "executed") for c in fired]
        new = self.session.notice
        if new is not None and new is not notice:
            mode = str(self.session.mode)
            out.append(CommandOutcome(new.t_s, new.command, "session", mode, new.kind, new.text))
        return tuple(out)

    def _tell(self, record: TickRecord) -> None:
        for listener in self.listeners:
            listener.on_tick(record)

    # -- calibration to the operator (the Calibrate button) ---------------------------------

    @property
    def _calibrating(self) -> bool:
        return self.calibration is not None and self.calibration.recording

    def _apply(self, action: dict[str, Any]) -> list[Command]:
        """An operator-screen action: calibration ones here, the rest to the session.

        While the gestures are recorded nothing may take the swarm off (its gestures are not
        commands then); emergency land always goes through.
        """
        session = self.session
        assert session is not None
        kind = action.get("type")
        if kind == "calibrate":
            self._start_calibration(action.get("gestures"))
            return []
        if kind == "cancel_calibration":
            self._cancel_calibration()
            return []
        if kind == "take_off" and self._calibrating:
            session.ignore_request(
                "take_off", "take off ignored: calibrating; finish or cancel the calibration first"
            )
            return []
        return session.apply_action(action)

    def _start_calibration(self, names: Any) -> None:
        """Start a calibration of ``names`` (command gesture names; None: all eight)."""
        session = self.session
        assert session is not None
        assert self.model is not None
        if self.calibration is not None and not self.calibration.finished:
            session.ignore_request("calibrate", "calibration already running")
            return
        no_camera = self.camera_warning()
        if no_camera:  # it would count down, then find too few hands
            session.ignore_request("calibrate", f"calibrate not possible: {no_camera}")
            return
        airborne = bool(np.any(self.fleet.state.airborne))
        if session.mode != Mode.LANDED or airborne:
            session.ignore_request(
                "calibrate", f"calibrate not possible in {session.mode} mode: land the swarm first"
            )
            return
        try:
            gestures = COMMAND_GESTURES if names is None else command_gestures(names)
        except ValueError as exc:
            session.ignore_request("calibrate", f"calibrate: {exc}")
            return
        self.calibration = LiveCalibration(
            self.model,
            self.t_s,
            self.cfg.gestures.calibration_out,
            self.cfg.gestures.min_confidence,
            gestures,
        )
        session.inform("calibrate", "calibrating: show each gesture as the screen asks")

    def _cancel_calibration(self) -> None:
        """Cancel a running calibration (nothing changes) or close a finished one's panel."""
        session = self.session
        calibration = self.calibration
        assert session is not None
        if calibration is None:
            return
        if calibration.finished:
            self.calibration = None
            return
        if not calibration.cancel():
            session.ignore_request("cancel_calibration", "too late to cancel: saving the model")
            return
        self.calibration = None
        self.stabilizer = GestureStabilizer(self.cfg.gestures)
        session.inform("cancel_calibration", "calibration cancelled: the model is unchanged")

    def _calibration_frame(self, frame: Frame, obs: HandObservation | None) -> list[Command]:
        """A frame while calibrating: its hand is recorded; the session sees no gesture."""
        assert self.session is not None
        assert self.calibration is not None
        t_s = self._pipeline_time(frame.timestamp_s)
        self.calibration.feed(t_s, None if obs is None else obs.landmarks_px)
        self.last_frame = frame
        self._last_frame_s = t_s
        return self.session.advance(t_s)

    def _calibration_boundary(self, t_s: float) -> None:
        """Between two frames: move the calibration on, swap in an accepted model."""
        calibration = self.calibration
        if calibration is None:
            return
        was_recording = calibration.recording
        outcome = calibration.advance(t_s)
        if was_recording and not calibration.recording:
            self.stabilizer = GestureStabilizer(self.cfg.gestures)  # gestures count afresh
        model = calibration.take_model()
        if model is not None:
            self.model = model
            log.info("gesture model swapped for the personal one")
        if outcome is not None and self.session is not None:
            self.session.inform("calibrate", outcome.message)

    def _note_formation(self) -> None:
        session = self.session
        assert session is not None
        if session.following and session.formation is not None and session.mode == Mode.FORMATION:
            p = session.formation
            self._formation_motion.add(p.center_m, p.spacing_m, p.rotation_rad)

    def snapshot(self) -> dict[str, Any]:
        """The operator-screen snapshot with the camera part filled in."""
        assert self.session is not None
        warnings = [w for w in (self.camera_warning(),) if w]
        snap = self.session.snapshot(camera=self._camera(), warnings=tuple(warnings))
        snap["status"]["dropped_frames"] = self.drops.count
        calibration = self.calibration
        snap["calibration"] = None if calibration is None else calibration.snapshot(self.t_s)
        snap["study"] = None  # study mode: app.study_runs.StudyPublisher fills it in
        return snap

    def _camera(self) -> dict[str, Any]:
        screen = self.cfg.screen
        frame = self.last_frame
        hands: list[dict[str, Any]] = []
        image: str | None = None
        if frame is not None:
            scale = np.array([screen.width_px, screen.height_px], dtype=float)
            hands = [
                {
                    "landmarks_px": (np.asarray(h.landmarks_norm)[:, :2] * scale).round(1).tolist(),
                    "handedness": str(h.handedness),
                }
                for h in frame.hands
            ]
            image = encode_jpeg(frame.image_bgr)
        return {
            "width_px": screen.width_px,
            "height_px": screen.height_px,
            "image_jpeg_b64": image,
            "hands": hands,
        }


def encode_jpeg(image_bgr: npt.NDArray[np.uint8] | None, width_px: int = 480) -> str | None:
    """A camera image as base64 JPEG, scaled down to ``width_px`` wide; None without an image."""
    if image_bgr is None:
        return None
    import cv2

    h, w = image_bgr.shape[:2]
    small: Any = image_bgr
    if w > width_px:
        small = cv2.resize(image_bgr, (width_px, round(h * width_px / w)))
    ok, data = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 70])
    return base64.b64encode(data.tobytes()).decode("ascii") if ok else None
