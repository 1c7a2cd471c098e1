"""The session writer: plain messages (topic, loop time, message) to MCAP and to Foxglove live.

:class:`SessionWriter` owns a ``foxglove-sdk`` context holding every SwarmPaint channel
(:mod:`~swarmpaint.app.recordings.messages`) and the Foxglove views derived from them
(:mod:`~swarmpaint.app.recordings.views`). Its sinks: an MCAP file, a live Foxglove WebSocket
server, or both, so the file and the live view carry the same channels.

The MCAP file grows as ``NAME.partial`` (:class:`swarmpaint.files.PartialFile`) and gets its
name when closed. The writer finishes a chunk and hands it to the operating system whenever the
first message of a loop time :data:`FLUSH_S` after the last flush comes (so a chunk holds whole
ticks), and a crash (even SIGKILL) loses at most about that much: the reader (:mod:`~swarmpaint.app.recordings.reader`) reads a cut file up to
its last complete chunk. The MCAP log time of a message is ``start_unix_ns`` (metadata) plus
its loop time; each payload keeps the loop time itself, bit for bit.

A recorder of the bus reuses the writer as it is: it writes the messages it decodes.
"""

from __future__ import annotations

import contextlib
import json
import logging
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import foxglove
from foxglove import Channel, Context
from foxglove.channels import LogChannel, SceneUpdateChannel
from foxglove.mcap import MCAPWriteOptions, MCAPWriter

from swarmpaint import __version__
from swarmpaint.app.recordings.messages import (
    CHANNELS,
    TOPIC_COMMANDS,
    TOPIC_FLEET,
    TOPIC_HANDS,
    TOPIC_PATH,
    VERSION_KEY,
    spec_of,
)
from swarmpaint.app.recordings.views import SceneBuilder, log_line
from swarmpaint.config import Config, to_dict
from swarmpaint.errors import OutputError
from swarmpaint.files import PartialFile

log = logging.getLogger(__name__)

FORMAT_NAME = "swarmpaint-session"
FORMAT_VERSION = 1
"""Version of the file as a whole (metadata and channel set); each channel has its own too."""
METADATA_NAME = "swarmpaint"
"""Name of the MCAP metadata record holding the format, version, configuration and meta."""
TOPIC_SCENE = "/swarmpaint/scene"
TOPIC_LOG = "/swarmpaint/log"
FLUSH_S = 1.0
"""Loop time between two flushes of the MCAP file [s]: what a crash may lose at most."""
VIEW_HZ = 20.0
"""Rate of the 3D scene [Hz of loop time]."""
CHUNK_BYTES = 256 * 1024
"""Largest uncompressed chunk [bytes]; a chunk also ends at every flush."""


@dataclass(frozen=True)
class LiveOptions:
    """Serve the session to Foxglove live: ``ws://host:port`` (port 0: any free port)."""

    port: int = 8766
    host: str = "127.0.0.1"


class _WriteErrors(logging.Filter):
    """The foxglove SDK logs a warning, with the Rust error inside, for every message it cannot
    write once a write has failed (a full disk). This keeps the first and drops the rest: the
    writer says once, when the file is closed, what went wrong."""

    LOGGER = "foxglove.log_sink_set"

    def __init__(self) -> None:
        super().__init__()
        self.first: str | None = None

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if "error logging message" not in text:
            return True
        if self.first is None:
            self.first = text
        return False

    def cause(self) -> str | None:
        """The operating system's reason of the first failed write (``No space left on device``)."""
        if self.first is None:
            return None
        found = re.search(r"OSError\(\d+, '([^']*)'\)", self.first)
        return found.group(1) if found else self.first

    def attach(self) -> None:
        logging.getLogger(self.LOGGER).addFilter(self)

    def detach(self) -> None:
        logging.getLogger(self.LOGGER).removeFilter(self)


class SessionWriter:
    """Writes a session's messages to an MCAP file (``path``) and/or a live Foxglove server.

    ``meta`` (JSON data) is stored with the configuration and the SwarmPaint version in the
    file's ``swarmpaint`` metadata record. ``clock_ns`` gives the wall-clock start (tests).
    """

    def __init__(
        self,
        cfg: Config,
        path: str | Path | None = None,
        *,
        meta: dict[str, Any] | None = None,
        live: LiveOptions | None = None,
        flush_s: float = FLUSH_S,
        view_hz: float = VIEW_HZ,
        clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.cfg = cfg
        self.path = None if path is None else Path(path)
        self.meta = meta or {}
        self.live = live
        self.flush_s = flush_s
        self.view_hz = view_hz
        self.clock_ns = clock_ns
        self.count = 0
        """Messages written to SwarmPaint's channels."""
        self.view_count = 0
        """Messages written to the Foxglove views (the scene and the log)."""
        self.server: Any = None
        """The live Foxglove server while open (``.port`` is its port)."""
        self._file: PartialFile | None = None
        self._context: Context | None = None
        self._mcap: MCAPWriter | None = None
        self._channels: dict[str, Channel] = {}
        self._scene_channel: SceneUpdateChannel | None = None
        self._log_channel: LogChannel | None = None
        self._scene = SceneBuilder(cfg, view_hz=view_hz)
        self._last_flush_s: float | None = None
        self._next_view_s = -float("inf")
        self._write_errors = _WriteErrors()
        self.start_ns = 0

    def metadata(self) -> dict[str, str]:
        """The ``swarmpaint`` metadata record: strings, as MCAP metadata must be."""
        return {
            "format": FORMAT_NAME,
            "format_version": str(FORMAT_VERSION),
            "swarmpaint_version": __version__,
            "start_unix_ns": str(self.start_ns),
            "started_utc": datetime.fromtimestamp(self.start_ns / 1e9, UTC).isoformat(),
            "config": json.dumps(to_dict(self.cfg), allow_nan=False),
            "meta": json.dumps(self.meta, allow_nan=False, default=str),
        }

    def open(self) -> SessionWriter:
        """Create the channels, start the file and/or the server; :class:`OutputError` if not."""
        self.start_ns = int(self.clock_ns())
        context = self._context = Context()
        self._channels = {
            topic: Channel(
                topic, schema=spec.json_schema, context=context, metadata={VERSION_KEY: "1"}
            )
            for topic, spec in CHANNELS.items()
        }
        self._scene_channel = SceneUpdateChannel(TOPIC_SCENE, context=context)
        self._log_channel = LogChannel(TOPIC_LOG, context=context)
        if self.path is not None:
            self._open_file(context)
        if self.live is not None:
            self._start_server(context)
        return self

    def _open_file(self, context: Context) -> None:
        assert self.path is not None
        self._file = PartialFile(self.path, "recording")
        self._write_errors.attach()
        options = MCAPWriteOptions(chunk_size=CHUNK_BYTES)
        try:
            self._mcap = foxglove.open_mcap(
                self._file.file, context=context, writer_options=options
            )
            self._mcap.write_metadata(METADATA_NAME, self.metadata())
            self._mcap.flush()
        except Exception as exc:  # foxglove-sdk raises its own error types for I/O
            self._file.discard()
            self._write_errors.detach()
            raise OutputError(f"cannot write recording {self.path}: {exc}") from exc

    def _start_server(self, context: Context) -> None:
        assert self.live is not None
        try:
            self.server = foxglove.start_server(
                name="SwarmPaint", host=self.live.host, port=self.live.port, context=context
            )
        except Exception as exc:  # e.g. the port is taken
            self.close()
            raise OutputError(
                f"cannot serve Foxglove on {self.live.host}:{self.live.port}: {exc}; "
                "give another --foxglove-port"
            ) from exc

    @property
    def url(self) -> str | None:
        """The live server's address for Foxglove's "Open connection", or None."""
        if self.server is None or self.live is None:
            return None
        return f"ws://{self.live.host}:{self.server.port}"

    def log_time_ns(self, t_s: float) -> int:
        """The MCAP log time of loop time ``t_s``."""
        return self.start_ns + round(t_s * 1e9)

    def write(self, topic: str, t_s: float, message: Any) -> None:
        """Write ``message`` (the plain object of ``topic``'s channel) at loop time ``t_s`` [s].

        Also updates the views it feeds (the scene, the log) and flushes the file when due.
        """
        spec = spec_of(topic)
        data = spec.dumps(message)
        self._maybe_flush(t_s)
        t_ns = self.log_time_ns(t_s)
        self._channels[topic].log(data, log_time=t_ns)
        self.count += 1
        self._feed_views(topic, t_s, t_ns, message)

    def _feed_views(self, topic: str, t_s: float, t_ns: int, message: Any) -> None:
        if topic == TOPIC_HANDS:
            self._scene.take_frame(message.frame)
        elif topic == TOPIC_PATH:
            self._scene.path = message.path
        elif topic == TOPIC_COMMANDS and self._log_channel is not None:
            self._log_channel.log(log_line(message, t_ns), log_time=t_ns)
            self.view_count += 1
        elif (
            topic == TOPIC_FLEET
            and self._scene_channel is not None
            and t_s + 1e-9 >= self._next_view_s
        ):
            self._next_view_s = max(self._next_view_s + 1.0 / self.view_hz, t_s)
            self._scene_channel.log(self._scene.scene(message, t_ns), log_time=t_ns)
            self.view_count += 1

    def _maybe_flush(self, t_s: float) -> None:
        """Flush what came before ``t_s`` once :attr:`flush_s` has passed: a chunk holds whole
        ticks (every message of a time), so a cut file ends at a tick boundary."""
        if self._mcap is None:
            return
        if self._last_flush_s is None:
            self._last_flush_s = t_s
        elif t_s - self._last_flush_s >= self.flush_s:
            self._mcap.flush()
            self._last_flush_s = t_s

    def close(self) -> Path | None:
        """Stop the server, finish the file and give it its name (returned); later calls: None."""
        if self.server is not None:
            self.server.stop()
            self.server = None
        mcap, part = self._mcap, self._file
        self._mcap, self._file = None, None
        if mcap is None or part is None:
            return None
        try:
            mcap.close()
            if self._write_errors.first is not None:  # the file stops at its first failed write
                raise OSError(self._write_errors.first)
        except Exception as exc:  # foxglove-sdk raises its own error types for I/O
            cause = self._write_errors.cause() or str(exc)
            kept = part.keep_partial()
            raise OutputError(
                f"cannot write recording {self.path} ({cause}): what was written before is kept "
                f"in {kept}, which replays up to its last whole chunk; free some space before the next recording"
            ) from exc
        finally:
            self._write_errors.detach()
        path = part.commit()
        log.info("wrote %d messages to %s", self.count, path)
        return path

    def discard(self) -> None:
        """Stop everything and remove the unfinished file."""
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self._mcap is not None:
            with contextlib.suppress(Exception):  # the file is removed anyway
                self._mcap.close()
            self._mcap = None
        if self._file is not None:
            self._file.discard()
            self._file = None
        self._write_errors.detach()

    def __enter__(self) -> SessionWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
