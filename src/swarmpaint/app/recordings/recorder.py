"""The run loop's recorder: every tick's messages to a :class:`SessionWriter` (``--record``).

A :class:`~swarmpaint.app.ticks.TickListener` of :class:`~swarmpaint.app.runtime.Runtime`:
each tick it writes the frames consumed, the gesture outputs, the operator actions, the command
outcomes, the path and the session mode when they changed and the fleet state, all stamped with the tick's loop time
(so the file's messages are in loop-time order). A frame that cannot be encoded (non-finite
landmarks, which the pipeline drops too) is counted in :attr:`SessionRecorder.skipped_frames`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from swarmpaint.app.recordings.messages import (
    TOPIC_ACTIONS,
    TOPIC_COMMANDS,
    TOPIC_FLEET,
    TOPIC_GESTURES,
    TOPIC_HANDS,
    TOPIC_MODE,
    TOPIC_PATH,
    HandFrame,
    ModeChange,
    OperatorAction,
    PathMessage,
)
from swarmpaint.app.recordings.writer import LiveOptions, SessionWriter
from swarmpaint.app.ticks import TickListener, TickRecord
from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.types import TimedPath

log = logging.getLogger(__name__)


class SessionRecorder:
    """Writes each tick of a run to ``writer`` (module docstring)."""

    def __init__(self, writer: SessionWriter) -> None:
        self.writer = writer
        self.skipped_frames = 0
        self._path: TimedPath | None = None
        self._path_version = 0
        self._mode: str | None = None

    def on_tick(self, tick: TickRecord) -> None:
        """Write one tick."""
        t_s, write = tick.t_s, self.writer.write
        for frame in tick.frames:
            try:
                write(TOPIC_HANDS, t_s, HandFrame(t_s, frame))
            except InputDataError as exc:
                self.skipped_frames += 1
                log.debug("frame not recorded: %s", exc)
        for gesture in tick.gestures:
            write(TOPIC_GESTURES, t_s, gesture)
        for action in tick.actions:
            write(TOPIC_ACTIONS, t_s, OperatorAction(t_s, action))
        for outcome in tick.outcomes:
            write(TOPIC_COMMANDS, t_s, outcome)
        if tick.state.path is not self._path:
            self._path = tick.state.path
            self._path_version += 1
            write(TOPIC_PATH, t_s, PathMessage(t_s, self._path_version, self._path))
        if tick.mode != self._mode:
            self._mode = tick.mode
            write(TOPIC_MODE, t_s, ModeChange(t_s, tick.mode))
        write(TOPIC_FLEET, t_s, tick.state)


@contextmanager
def recording_listeners(
    cfg: Config,
    path: str | Path | None,
    live: LiveOptions | None,
    meta: dict[str, Any],
    announce: Callable[[str], None],
) -> Iterator[list[TickListener]]:
    """The run loop's listeners for ``--record FILE.mcap`` (``path``) and ``--foxglove`` (``live``).

    None of both: no listener. The file is finished and named when the block ends, by an error
    too (what was recorded is kept), unless nothing was (a run stopped before its first tick,
    which leaves an earlier file of that name as it was); ``announce`` gets the live address and
    the file written.
    """
    if path is None and live is None:
        yield []
        return
    writer = SessionWriter(cfg, path, meta=meta, live=live).open()
    if writer.url is not None:
        announce(f"Foxglove: open a connection to {writer.url} (layout: docs/foxglove-layout.json)")
    recorder = SessionRecorder(writer)
    try:
        yield [recorder]
    finally:
        if writer.count == 0 and path is not None:  # stopped before the first tick
            writer.discard()
            announce(
                f"nothing was recorded: the run stopped before its first tick; {path} is as it was"
            )
            written = None
        else:
            written = writer.close()
        if written is not None:
            announce(
                f"recorded {writer.count + writer.view_count} messages to {written} "
                f"({writer.count} of SwarmPaint's channels, {writer.view_count} Foxglove views)"
            )
