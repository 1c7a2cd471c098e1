"""Reading a SwarmPaint MCAP recording back, a cut one (a killed process) up to its last chunk.

:func:`read_session` reads the file record by record (``mcap``'s stream reader, chunks checked
against their CRC). A file cut off part-way, as a crash leaves it, ends in a partial record:
everything before it is kept and :attr:`SessionRecording.truncated` says so, with the bytes read
and the loop time reached. Refused with one :class:`~swarmpaint.errors.InputDataError` line: a
file that is not MCAP, one cut inside its header, one without SwarmPaint's metadata (another
program's MCAP), a channel of another schema version, a message that does not decode, a
message stamped outside ``0..recording.max_duration_s``, and damage (a record that does not
read) before the data's end of a file that is whole.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk

from swarmpaint.app.recordings.messages import (
    CHANNELS,
    TOPIC_ACTIONS,
    TOPIC_HANDS,
    VERSION_KEY,
    ChannelSpec,
)
from swarmpaint.app.recordings.writer import FORMAT_NAME, FORMAT_VERSION, METADATA_NAME
from swarmpaint.config import Config, from_dict
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.files import read_bytes

MCAP_MAGIC = b"\x89MCAP0\r\n"
_GZIP_MAGIC = b"\x1f\x8b"


@dataclass
class SessionRecording:
    """What a recording holds: its metadata, configuration and decoded messages per topic."""

    path: Path
    metadata: dict[str, str]
    config: Config
    meta: dict[str, Any]
    """The run's description (source, recording it replayed, ...)."""
    messages: dict[str, list[Any]] = field(default_factory=dict)
    """Decoded messages of every SwarmPaint topic, in file order (loop-time order)."""
    logged_s: dict[str, list[float]] = field(default_factory=dict)
    """When each message of :attr:`messages` was written [s], in the same order: its MCAP log
    time from the recording's start (a session's loop time; the fleet time of a bus recording)."""
    counts: dict[str, int] = field(default_factory=dict)
    """Messages per topic, the Foxglove views included."""
    truncated: bool = False
    """True when the file ends part-way through a record (the writer never closed it)."""
    bytes_read: int = 0
    """Bytes up to the end of the last complete record."""
    size_bytes: int = 0
    end_s: float = 0.0
    """Loop time of the last message read [s]."""

    def of(self, topic: str) -> list[Any]:
        """The decoded messages of ``topic`` (empty when none)."""
        return self.messages.get(topic, [])

    def describe(self) -> str:
        """One line: what was read and, for a cut file, how much."""
        n = sum(self.counts.values())
        text = f"{self.path}: {n} messages up to {self.end_s:.2f} s"
        if self.truncated:
            text += (
                f"; the file is cut off (a crash?): read {self.bytes_read} of {self.size_bytes}"
                f" bytes, up to its last complete chunk"
            )
        return text


def read_session(path: str | Path) -> SessionRecording:
    """Read the recording at ``path`` (module docstring)."""
    p = Path(path)
    data = read_bytes(p, "recording")
    _check_start(p, data)
    stream = io.BytesIO(data)
    state = _ReadState(p)
    try:
        for record in StreamReader(stream, emit_chunks=True).records:
            state.take(record)
            state.good_offset = stream.tell()
    except InputDataError:
        raise
    except Exception as exc:  # McapError, struct.error, zstandard.ZstdError, ...: a broken record
        state.broken(exc, whole=data.endswith(MCAP_MAGIC))
    return state.finish(len(data))


def _check_start(path: Path, data: bytes) -> None:
    if data[:2] == _GZIP_MAGIC or data[:1] == b"{":
        raise InputDataError(
            f"{path} is a landmark recording (JSON Lines), not MCAP: replay it as it is or "
            f"convert it with `swarmpaint replay --convert {path} --out FILE.mcap`"
        )
    if data[:MAGIC_SIZE] != MCAP_MAGIC[: len(data[:MAGIC_SIZE])] or not data:
        raise InputDataError(
            f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)"
        )
    if len(data) < MAGIC_SIZE + 9:
        raise InputDataError(f"{path}: MCAP file cut off inside its header ({len(data)} bytes)")


_IN_TICK_ORDER = (TOPIC_HANDS, TOPIC_ACTIONS)
"""The re-run's inputs: written in the order the loop consumed them, so never back in time."""


class _ReadState:
    """Records taken so far; chunks are opened and their messages decoded as they come."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.metadata: dict[str, str] | None = None
        self.header_seen = False
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.messages: dict[str, list[Any]] = {}
        self.log_ns: dict[str, list[int]] = {}
        self.counts: dict[str, int] = {}
        self.truncated = False
        self.error = ""
        self.good_offset = 0
        self.complete = False
        self.data_end = False
        self.end_ns: int | None = None

    def broken(self, exc: Exception, whole: bool) -> None:
        """A record that does not read: the file was cut off there (a crash), and is read up to
        it. Before the data's end in a whole file (it ends in MCAP's closing magic) it is
        damage instead, refused: replaying the part before it would pass for the whole run."""
        if whole and not self.data_end:
            raise InputDataError(
                f"{self.path} is damaged after byte {self.good_offset} ({exc}); the file is whole "
                "(not cut off by a crash), so replaying only its start would hide the damage: use "
                "an undamaged copy"
            )
        self.truncated = True
        self.error = str(exc)

    def take(self, record: Any) -> None:
        if isinstance(record, Chunk):
            for inner in breakup_chunk(record, validate_crc=True):
                self.take(inner)
        elif isinstance(record, Header):
            self.header_seen = True
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self._take_channel(record)
        elif isinstance(record, Metadata) and record.name == METADATA_NAME:
            self.metadata = dict(record.metadata)
        elif isinstance(record, Message):
            self._take_message(record)
        elif isinstance(record, DataEnd):
            self.data_end = True
        elif isinstance(record, Footer):
            self.complete = True

    def _take_channel(self, channel: Channel) -> None:
        if self.metadata is None:  # SwarmPaint writes its metadata before any channel
            raise _not_ours(self.path)
        self.channels[channel.id] = channel
        spec = CHANNELS.get(channel.topic)
        if spec is None:
            return
        schema = self.schemas.get(channel.schema_id)
        name = None if schema is None else schema.name
        version = channel.metadata.get(VERSION_KEY)
        if name != spec.schema_name or version != str(spec.version):
            raise InputDataError(
                f"{self.path}: channel {channel.topic} holds {name} version {version}; this "
                f"SwarmPaint reads {spec.schema_name} version {spec.version} (record it anew or "
                "use the SwarmPaint version that wrote it)"
            )

    def _take_message(self, message: Message) -> None:
        channel = self.channels.get(message.channel_id)
        if channel is None:
            raise InputDataError(f"{self.path}: message on unknown channel {message.channel_id}")
        topic = channel.topic
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.end_ns = (
            message.log_time if self.end_ns is None else max(self.end_ns, message.log_time)
        )
        spec: ChannelSpec | None = CHANNELS.get(topic)
        if spec is not None:
            try:
                decoded = spec.loads(message.data)
            except InputDataError as exc:
                raise InputDataError(f"{self.path}: {exc}") from None
            earlier = self.messages.setdefault(topic, [])
            if topic in _IN_TICK_ORDER and earlier and decoded.tick_s < earlier[-1].tick_s:
                raise InputDataError(
                    f"{self.path}: {topic} message {len(earlier) + 1}: tick_s "
                    f"{decoded.tick_s:g} is before the previous message's "
                    f"{earlier[-1].tick_s:g}; the file was edited or written by another program"
                )
            earlier.append(decoded)
            self.log_ns.setdefault(topic, []).append(message.log_time)

    def finish(self, size: int) -> SessionRecording:
        if not self.header_seen:
            raise InputDataError(f"{self.path}: MCAP file cut off inside its header")
        metadata = self._metadata()
        start = metadata.get("start_unix_ns", "")
        if not (start.isascii() and start.isdigit()):  # "²" is a digit to isdigit, not to int
            raise InputDataError(
                f"{self.path}: metadata 'start_unix_ns' = {start[:40]!r} is not a whole number "
                "of nanoseconds (SwarmPaint writes the run's start there)"
            )
        start_ns = int(start)
        end_s = 0.0 if self.end_ns is None else (self.end_ns - start_ns) / 1e9
        config = _config(self.path, metadata)
        if not -1.0 <= end_s <= config.recording.max_duration_s:
            raise InputDataError(
                f"{self.path}: a message is stamped {end_s:.1f} s after the recording's start, "
                f"outside 0..recording.max_duration_s = {config.recording.max_duration_s:g} s; "
                "the file was edited or written by another program"
            )
        return SessionRecording(
            path=self.path,
            metadata=metadata,
            config=config,
            meta=_json(self.path, metadata, "meta"),
            messages=self.messages,
            logged_s={t: [(ns - start_ns) / 1e9 for ns in v] for t, v in self.log_ns.items()},
            counts=self.counts,
            truncated=self.truncated,
            bytes_read=size if self.complete else self.good_offset,
            size_bytes=size,
            end_s=end_s,
        )

    def _metadata(self) -> dict[str, str]:
        metadata = self.metadata
        if metadata is None and self.truncated:
            raise InputDataError(
                f"{self.path}: MCAP file cut off before its SwarmPaint metadata (the first "
                f"{self.good_offset} bytes are whole): nothing to replay"
            )
        if metadata is None or metadata.get("format") != FORMAT_NAME:
            raise _not_ours(self.path)
        if metadata.get("format_version") != str(FORMAT_VERSION):
            raise InputDataError(
                f"{self.path}: recording format version {metadata.get('format_version')}, this "
                f"SwarmPaint reads version {FORMAT_VERSION}"
            )
        return metadata


def _not_ours(path: Path) -> InputDataError:
    return InputDataError(
        f"{path} is an MCAP file but not a SwarmPaint recording (no '{METADATA_NAME}' metadata "
        f"of format {FORMAT_NAME} before its channels)"
    )


def _json(path: Path, metadata: dict[str, str], key: str) -> dict[str, Any]:
    try:
        value = json.loads(metadata.get(key, "{}"))
    except ValueError as exc:
        raise InputDataError(f"{path}: metadata {key!r} is not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise InputDataError(f"{path}: metadata {key!r} is not a JSON object")
    return value


def _config(path: Path, metadata: dict[str, str]) -> Config:
    try:
        return from_dict(_json(path, metadata, "config"))
    except ConfigError as exc:
        raise InputDataError(f"{path}: the recorded configuration is refused: {exc}") from None
