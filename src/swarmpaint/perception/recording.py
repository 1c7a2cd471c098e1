"""Landmark recordings: a stream of hand observations saved to a file and replayed (paper III.B).

A recording is JSON Lines, gzip-compressed when the file name ends in ``.gz`` (detected from the
content on reading). Line 1 is a header, every further line one frame::

    {"format": "swarmpaint-landmarks", "version": 1, "meta": {...}}
    {"t_s": 0.04, "hands": [{"handedness": "right", "score": 0.98, "width_px": 640,
      "height_px": 480, "landmarks": [[x, y, z], ... 21], "world_m": [[x, y, z], ... 21] | null}]}

``landmarks`` are normalized image coordinates as in :class:`HandObservation` (x, y in 0..1 of
the image, y down; z relative depth in the scale of x), ``handedness`` the person's actual hand.
Timestamps must not decrease. Images are not stored. Reading a malformed file raises
:class:`~swarmpaint.errors.InputDataError` naming the line; NaN or infinite values are refused
on reading and on writing. A replay follows the recorded timing, so reading also refuses gaps
between frames longer than ``recording.max_gap_s`` and recordings longer than
``recording.max_duration_s`` (:class:`~swarmpaint.config.RecordingConfig`): a time stamp of
1e7 s would otherwise keep a replay waiting for months.

A file being written gets its name only when it is complete: frames go to ``NAME.partial``,
renamed to ``NAME`` when the writer closes (a crash leaves the ``.partial`` file, whose whole
lines are still readable).
"""

from __future__ import annotations

import gzip
import io
import json
import logging
import math
import threading
import time
import zlib
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import RecordingConfig
from swarmpaint.errors import InputDataError
from swarmpaint.files import PartialFile, check_input_file
from swarmpaint.parsing import loads_json
from swarmpaint.perception.types import (
    MAX_COORDINATE,
    N_LANDMARKS,
    Frame,
    Handedness,
    HandObservation,
)

log = logging.getLogger(__name__)

FORMAT_NAME = "swarmpaint-landmarks"
FORMAT_VERSION = 1
_GZIP_MAGIC = b"\x1f\x8b"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
MAX_IMAGE_PX = 100_000
"""Largest image width or height accepted in a recording [px]."""


def write_recording(path: str | Path, frames: Iterable[Frame], meta: dict[str, Any]) -> int:
    """Write ``frames`` (their hands, not images) to ``path``; the number of frames written.

    gzip-compressed when ``path`` ends in ``.gz``. Raises :class:`InputDataError` for non-finite
    landmarks or decreasing timestamps; the file is then not written at all (an existing one is
    kept as it was).
    """
    writer = RecordingWriter(path, meta, flush_every_frame=False).open()
    try:
        for frame in frames:
            writer.write(frame)
    except BaseException:
        writer.discard()
        raise
    writer.close()
    return writer.count


class RecordingWriter:
    """Writes a recording frame by frame as the frames come (a live session's landmark stream).

    :meth:`open` writes the header; :meth:`write` appends one line per frame; :meth:`close`
    finishes the file. With ``flush_every_frame`` each line is handed to the operating system as
    it is written (gzip: a sync flush), so a crash loses at most the frame being written. Until
    :meth:`close` the file is ``NAME.partial`` (module docstring); after a crash a plain one
    ends at the last whole line, a ``.gz`` one lacks only the gzip trailer (``gzip -dc`` still
    recovers every flushed line). Safe to call from a producer thread while
    another thread closes it; :meth:`write` after :meth:`close` raises :class:`InputDataError`.
    """

    def __init__(
        self, path: str | Path, meta: dict[str, Any], flush_every_frame: bool = True
    ) -> None:
        self.path = Path(path)
        self.meta = meta
        self.flush_every_frame = flush_every_frame
        self.count = 0
        self._out: io.TextIOWrapper | None = None
        self._file: PartialFile | None = None
        self._last_t_s = -math.inf
        self._lock = threading.Lock()

    def open(self) -> RecordingWriter:
        """Create the file and write the header; :class:`InputDataError` if it cannot be written."""
        header = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "meta": self.meta}
        line = _dumps(header, "the header (meta)") + "\n"
        with self._lock:
            self._file = PartialFile(self.path, "recording")
            raw: Any = self._file.file
            if self.path.suffix == ".gz":
                raw = gzip.GzipFile(filename=self.path.name, mode="wb", fileobj=raw)
            self._out = io.TextIOWrapper(raw, encoding="utf-8", newline="\n")
            self._out.write(line)
            self._flush()
        return self

    def write(self, frame: Frame) -> None:
        """Append one frame (hands only; its image is not stored)."""
        line = _dumps(frame_to_dict(frame), f"frame {self.count}") + "\n"
        with self._lock:
            if self._out is None:
                raise InputDataError(f"recording {self.path} is not open for writing")
            if not frame.timestamp_s >= self._last_t_s:
                raise InputDataError(
                    f"frame {self.count}: timestamp {frame.timestamp_s} s is before "
                    f"{self._last_t_s} s"
                )
            self._out.write(line)
            self._last_t_s = frame.timestamp_s
            self.count += 1
            self._flush()

    def _flush(self) -> None:
        if self.flush_every_frame and self._out is not None:
            self._out.flush()

    def close(self) -> None:
        """Finish the file; later calls do nothing."""
        with self._lock:
            if self._out is None or self._file is None:
                return
            self._end_stream()
            self._file.commit()
        log.info("wrote %d frames to %s", self.count, self.path)

    def _end_stream(self) -> None:
        """Flush the text layer and finish the gzip stream, leaving the file itself open."""
        if self._out is not None:
            inner = self._out.detach()
            self._out = None
            if isinstance(inner, gzip.GzipFile):
                inner.close()

    def discard(self) -> None:
        """Stop writing and remove the unfinished file; later calls do nothing."""
        with self._lock:
            if self._out is None or self._file is None:
                return
            self._end_stream()
            self._file.discard()

    def __enter__(self) -> RecordingWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _dumps(value: dict[str, Any], what: str) -> str:
    try:
        return json.dumps(value, allow_nan=False, separators=(",", ":"))
    except ValueError as exc:
        raise InputDataError(
            f"{what} holds NaN or infinite values; they cannot be recorded"
        ) from exc
    except TypeError as exc:
        raise InputDataError(f"{what} is not JSON-serializable: {exc}") from exc


def frame_to_dict(frame: Frame) -> dict[str, Any]:
    """One frame as the JSON object of a recording line."""
    return {"t_s": float(frame.timestamp_s), "hands": [_hand_to_dict(h) for h in frame.hands]}


def _hand_to_dict(hand: HandObservation) -> dict[str, Any]:
    world = hand.world_landmarks_m
    return {
        "handedness": str(hand.handedness),
        "score": float(hand.handedness_score),
        "width_px": int(hand.image_width_px),
        "height_px": int(hand.image_height_px),
        "landmarks": np.asarray(hand.landmarks_norm, dtype=float).tolist(),
        "world_m": None if world is None else np.asarray(world, dtype=float).tolist(),
    }


def read_recording(
    path: str | Path, limits: RecordingConfig | None = None
) -> tuple[dict[str, Any], list[Frame]]:
    """The header's ``meta`` and every frame of a recording (checked against ``limits``)."""
    with _open_text(Path(path)) as lines:
        meta = _read_header(lines, path)
        return meta, list(_read_frames(lines, path, limits or RecordingConfig()))


def iter_recording(path: str | Path, limits: RecordingConfig | None = None) -> Iterator[Frame]:
    """The frames of a recording, read one line at a time."""
    with _open_text(Path(path)) as lines:
        _read_header(lines, path)
        yield from _read_frames(lines, path, limits or RecordingConfig())


def read_meta(path: str | Path) -> dict[str, Any]:
    """Only the header's ``meta`` of a recording."""
    with _open_text(Path(path)) as lines:
        return _read_header(lines, path)


def _open_text(path: Path) -> IO[str]:
    check_input_file(path, "recording")
    try:
        with path.open("rb") as probe:
            start = probe.read(len(_MCAP_MAGIC))
        if start == _MCAP_MAGIC:
            raise InputDataError(
                f"{path} is an MCAP session recording, not a landmark recording: replay it with "
                f"`swarmpaint replay {path}`"
            )
        gzipped = start[:2] == _GZIP_MAGIC
        raw: Any = gzip.open(path, "rb") if gzipped else path.open("rb")  # noqa: SIM115
    except OSError as exc:
        raise InputDataError(f"cannot open recording {path}: {exc}") from exc
    return io.TextIOWrapper(raw, encoding="utf-8-sig")


def _read_header(lines: IO[str], path: str | Path) -> dict[str, Any]:
    first = _next_line(lines, path)
    if first is None or not first.strip():
        what = "empty file" if first is None else "line 1 is blank"
        raise InputDataError(f"{path}: {what}, expected a {FORMAT_NAME} header on line 1")
    header = _parse_json(first, path, 1)
    if header.get("format") != FORMAT_NAME:
        raise InputDataError(f"{path} line 1: not a {FORMAT_NAME} header: {first[:80]!r}")
    if header.get("version") != FORMAT_VERSION:
        raise InputDataError(
            f"{path} line 1: format version {header.get('version')!r}, this SwarmPaint reads "
            f"version {FORMAT_VERSION}"
        )
    meta = header.get("meta", {})
    if not isinstance(meta, dict):
        raise InputDataError(f"{path} line 1: 'meta' must be an object")
    return meta


def _next_line(lines: IO[str], path: str | Path) -> str | None:
    try:
        line = lines.readline()
    except (OSError, EOFError, UnicodeDecodeError, zlib.error) as exc:
        raise InputDataError(f"{path}: unreadable ({exc}); is it truncated?") from exc
    return line or None


def _read_frames(lines: IO[str], path: str | Path, limits: RecordingConfig) -> Iterator[Frame]:
    number, last_t_s, first_t_s = 1, -math.inf, math.nan
    while (line := _next_line(lines, path)) is not None:
        number += 1
        if not line.strip():
            continue
        value = _parse_json(line, path, number)
        try:
            frame = frame_from_dict(value)
        except InputDataError as exc:
            raise InputDataError(f"{path} line {number}: {exc}") from None
        if frame.timestamp_s < last_t_s:
            raise InputDataError(
                f"{path} line {number}: t_s {frame.timestamp_s} is before the previous "
                f"frame's {last_t_s}; timestamps must not decrease"
            )
        if math.isnan(first_t_s):
            first_t_s = frame.timestamp_s
        _check_timing(frame.timestamp_s, last_t_s, first_t_s, limits, f"{path} line {number}")
        last_t_s = frame.timestamp_s
        yield frame


def _check_timing(
    t_s: float, last_t_s: float, first_t_s: float, limits: RecordingConfig, where: str
) -> None:
    """Refuse gaps and durations a replay could not sit through (module docstring)."""
    if math.isfinite(last_t_s) and t_s - last_t_s > limits.max_gap_s:
        raise InputDataError(
            f"{where}: t_s {t_s:g} comes {t_s - last_t_s:g} s after the previous frame, more "
            f"than recording.max_gap_s = {limits.max_gap_s:g} s; is the time stamp wrong?"
        )
    if t_s - first_t_s > limits.max_duration_s:
        raise InputDataError(
            f"{where}: t_s {t_s:g} is {t_s - first_t_s:g} s after the first frame, more than "
            f"recording.max_duration_s = {limits.max_duration_s:g} s"
        )


def _parse_json(line: str, path: str | Path, number: int) -> dict[str, Any]:
    try:
        value = loads_json(line)
    except InputDataError as exc:
        raise InputDataError(f"{path} line {number}: {exc}") from None
    if not isinstance(value, dict):
        raise InputDataError(f"{path} line {number}: expected a JSON object")
    return value


def frame_from_dict(value: dict[str, Any]) -> Frame:
    """One recording line's object as a :class:`Frame`; :class:`InputDataError` if malformed."""
    t_s = value.get("t_s")
    if isinstance(t_s, bool) or not isinstance(t_s, int | float) or not math.isfinite(t_s):
        raise InputDataError(f"'t_s' must be a finite number of seconds, got {t_s!r}")
    hands = value.get("hands", [])
    if not isinstance(hands, list):
        raise InputDataError("'hands' must be a list")
    observations = tuple(_hand_from_dict(h, float(t_s), i) for i, h in enumerate(hands))
    return Frame(timestamp_s=float(t_s), hands=observations)


def _hand_from_dict(value: Any, t_s: float, index: int) -> HandObservation:
    if not isinstance(value, dict):
        raise InputDataError(f"hand {index} must be an object")
    try:
        handedness = Handedness(str(value["handedness"]))
        width_px, height_px = int(value["width_px"]), int(value["height_px"])
        score = float(value.get("score", 1.0))
    except (KeyError, ValueError, TypeError) as exc:
        raise InputDataError(
            f"hand {index}: needs 'handedness' (left/right), integer 'width_px' and "
            f"'height_px' and a numeric 'score' ({exc})"
        ) from exc
    if not (0 < width_px <= MAX_IMAGE_PX and 0 < height_px <= MAX_IMAGE_PX):
        raise InputDataError(
            f"hand {index}: image size {width_px}x{height_px} px must be positive and at most "
            f"{MAX_IMAGE_PX} px"
        )
    world = value.get("world_m")
    return HandObservation(
        landmarks_norm=_landmarks(value.get("landmarks"), f"hand {index} landmarks"),
        handedness=handedness,
        image_width_px=width_px,
        image_height_px=height_px,
        timestamp_s=t_s,
        handedness_score=score,
        world_landmarks_m=None if world is None else _landmarks(world, f"hand {index} world_m"),
    )


def _landmarks(value: Any, what: str) -> npt.NDArray[np.float64]:
    if not _is_point_list(value):
        raise InputDataError(f"{what}: expected 21 [x, y, z] lists of numbers")
    points = np.array(value, dtype=np.float64)
    if not np.isfinite(points).all():
        bad = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
        raise InputDataError(f"{what}: landmark {bad} is NaN or infinite")
    if (np.abs(points) > MAX_COORDINATE).any():
        bad = int(np.flatnonzero((np.abs(points) > MAX_COORDINATE).any(axis=1))[0])
        raise InputDataError(
            f"{what}: landmark {bad} has a coordinate beyond ±{MAX_COORDINATE:g}; is the file "
            "damaged?"
        )
    return points


def _is_point_list(value: Any) -> bool:
    """True for a list of N_LANDMARKS lists of three JSON numbers (not strings or booleans)."""
    return (
        isinstance(value, list)
        and len(value) == N_LANDMARKS
        and all(
            isinstance(p, list) and len(p) == 3 and all(type(c) in (int, float) for c in p)
            for p in value
        )
    )


class RecordingSource:
    """Replays a recording's frames (no images), at the original timing or as fast as possible.

    With ``realtime`` each frame is released when ``clock() - start`` reaches its timestamp
    relative to the first frame, waiting with ``sleep``; tests inject a fake clock and sleep.
    """

    def __init__(
        self,
        path: str | Path,
        realtime: bool = True,
        clock: Callable[[], float] | None = None,
        sleep: Callable[[float], None] | None = None,
    ) -> None:
        self.path = Path(path)
        self.realtime = realtime
        self.clock = clock
        self.sleep = sleep

    def meta(self) -> dict[str, Any]:
        """The recording's header ``meta``."""
        return read_meta(self.path)

    def __iter__(self) -> Iterator[Frame]:
        clock = self.clock or time.monotonic
        sleep = self.sleep or time.sleep
        start_s: float | None = None
        first_t_s = 0.0
        for frame in iter_recording(self.path):
            if self.realtime:
                if start_s is None:
                    start_s, first_t_s = clock(), frame.timestamp_s
                wait_s = (frame.timestamp_s - first_t_s) - (clock() - start_s)
                if wait_s > 0:
                    sleep(wait_s)
            yield frame
