"""Messages between the operator server and its pages: snapshot encoding and action validation.

Snapshots (server -> page) are plain dicts that may hold numpy arrays and non-finite floats; they are
encoded as strict JSON (``NaN`` and infinities become ``null``, which browsers can parse). The drawn
path is sent apart from the snapshots, once per change: a snapshot carries ``path_version`` and the
page keeps the ``{"type": "path", "version": v, "path": {...}}`` message it got last. A page that
acknowledges each snapshot it has handled (``{"type": "ack"}``, answered by the next snapshot
rather than a reply) gets at most :data:`MAX_UNACKED` snapshots ahead of it, always the newest: a
slow page skips snapshots instead of working through a queue of old ones.

Actions (page -> server) are checked against the closed set of the operator screen (paper III.A:
take off, land, emergency land, and the mouse-drawn path that the paper uses as the baseline input;
the answers to a shape suggestion, accept the fitted shape or keep the stroke as drawn; calibrating
the gesture model to the operator, with the command gestures to record) and
normalized, so that the session layer only ever sees well-formed actions. A user study (issue 11)
adds :data:`STUDY_ACTION_TYPES`: start the next trial, and the answers to a questionnaire, checked
here for shape and size only (their content is checked against the questionnaire where the study
consumes them); they are refused unless the server's snapshots carry a study. Every incoming
WebSocket message, whatever its bytes, gets exactly one reply from :func:`reply_to`: an
``action_result`` with ``ok`` true, or ``ok`` false and a one-line ``reason``. The work per message
is bounded: at most :data:`MAX_MESSAGE_BYTES`, integers of at most :data:`MAX_INT_DIGITS` digits,
nesting as deep as the parser allows, :data:`MAX_PATH_POINTS` points.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.types import COMMAND_GESTURES, command_gestures
from swarmpaint.trajectory.types import MAX_PATH_POINTS as MAX_PATH_POINTS

ACTION_TYPES: tuple[str, ...] = (
    "take_off",
    "land",
    "emergency_land",
    "mouse_path",
    "clear_path",
    "calibrate",
    "cancel_calibration",
    "accept_shape",
    "keep_stroke",
)
STUDY_ACTION_TYPES: tuple[str, ...] = ("study_answers", "study_next")
"""Actions of a running user study, refused outside study mode (see :func:`reply_to`)."""
MAX_STUDY_TEXT_CHARS = 2000
"""Longest text in a study action (a comment, a condition id, an answer id) [characters]."""
MAX_STUDY_ENTRIES = 64
"""Most entries in the answers object and in each questionnaire's object of answers."""
ACK = {"type": "ack"}
"""A page's acknowledgement of one snapshot (flow control; never queued as an action)."""
MAX_UNACKED = 1
"""Snapshots sent to an acknowledging page and not yet acknowledged, at most."""
MAX_MESSAGE_BYTES = 256 * 1024
"""Largest action message accepted [bytes] (a 5000-point path is about 120 kB)."""
MAX_INT_DIGITS = 20
"""Longest integer literal accepted in an action (Python refuses to read 4300+ digits)."""
MAX_REASON_CHARS = 240
"""Longest error reason sent back to a page."""


def jsonable(value: Any) -> Any:
    """``value`` with numpy arrays and scalars turned into lists and numbers, non-finite -> None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            return jsonable(value.astype(object).tolist())
        return value.tolist()
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def encode_snapshot(snapshot: dict[str, Any]) -> str:
    """Strict JSON text of a snapshot; raises InputDataError when a value cannot be encoded."""
    try:
        return json.dumps(jsonable(snapshot), allow_nan=False, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise InputDataError(
            f"snapshot cannot be sent to the operator screen: {exc}; "
            "use numbers, strings, booleans, lists, dicts or numpy arrays"
        ) from exc


def encode_path(path: Any) -> str:
    """Strict JSON text of a snapshot's drawn ``path`` value (encoded once per change)."""
    return encode_snapshot({"path": path})[len('{"path":') : -1]


def path_message(version: int, path_json: str) -> str:
    """The ``path`` message for pages: the path (JSON from :func:`encode_path`) of ``version``."""
    return f'{{"type":"path","version":{version},"path":{path_json}}}'


FRAME_ARRAYS: tuple[tuple[tuple[str, ...], str, int], ...] = (
    (("drones", "positions_m"), "float32", 3),
    (("drones", "airborne"), "uint8", 0),
    (("targets_m",), "float32", 3),
)
"""The per-drone arrays a snapshot frame carries as binary: key path, element type, columns (0 for
one value per drone). They are what grows with the swarm: at 16 000 drones they are 2 MB of JSON
text that took 73 ms to encode, and 392 kB of float32 that take 0.23 ms (``swarmpaint bench ui``)."""


def encode_frame(snapshot: dict[str, Any]) -> bytes:
    """One binary WebSocket message holding ``snapshot``: its per-drone arrays
    (:data:`FRAME_ARRAYS`) as little-endian binary, everything else as strict JSON.

    Layout: a uint32 (little-endian) length ``h``, ``h`` bytes of UTF-8 JSON, zero bytes up to a
    multiple of 4, then the arrays, each starting at a multiple of 4. The JSON is the snapshot
    without those arrays plus ``"binary": [{"key": "drones.positions_m", "dtype": "float32",
    "shape": [n, 3], "offset": o}, ...]`` (``o`` in bytes from the end of the padding). A missing or null array
    stays as it is in the JSON. Raises InputDataError when a value cannot be encoded.
    """
    rest: dict[str, Any] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in snapshot.items()}
    arrays: list[tuple[str, npt.NDArray[Any]]] = []
    for path, dtype, cols in FRAME_ARRAYS:
        parent: dict[str, Any] = rest
        for key in path[:-1]:
            child = parent.get(key)
            parent = child if isinstance(child, dict) else {}
        value = parent.get(path[-1])
        if value is None:
            continue
        try:
            array = np.asarray(value, dtype=dtype)
            array = array.reshape(-1, cols) if cols else array.reshape(-1)
        except (TypeError, ValueError, OverflowError) as exc:
            raise InputDataError(
                f"snapshot {'.'.join(path)} cannot be sent to the operator screen: {exc}; "
                f"give {'(n, ' + str(cols) + ') numbers' if cols else 'n booleans'}"
            ) from exc
        del parent[path[-1]]
        arrays.append((".".join(path), np.ascontiguousarray(array, array.dtype.newbyteorder("<"))))
    offsets = [0]
    for _, array in arrays:
        offsets.append(_aligned(offsets[-1] + array.nbytes))
    header = [
        {"key": key, "dtype": array.dtype.name, "shape": list(array.shape), "offset": offset}
        for (key, array), offset in zip(arrays, offsets, strict=False)
    ]
    text = encode_snapshot({**rest, "binary": header}).encode()
    start = _aligned(4 + len(text))
    out = bytearray(start + offsets[-1])
    out[:4] = len(text).to_bytes(4, "little")
    out[4 : 4 + len(text)] = text
    for (_, array), offset in zip(arrays, offsets, strict=False):
        out[start + offset : start + offset + array.nbytes] = array.tobytes()
    return bytes(out)


def _aligned(n: int) -> int:
    return (n + 3) // 4 * 4


def decode_frame(data: bytes) -> dict[str, Any]:
    """The snapshot of a frame from :func:`encode_frame`, with its arrays as nested lists (what
    a page's decoder does, for clients written in Python). Raises InputDataError when ``data``
    is not such a frame."""
    try:
        length = int.from_bytes(data[:4], "little")
        if len(data) < 4 + length:
            raise ValueError(f"{len(data)} bytes, shorter than its header of {length}")
        snapshot: dict[str, Any] = json.loads(data[4 : 4 + length])
        start = _aligned(4 + length)
        for entry in snapshot.pop("binary"):
            count = int(np.prod(entry["shape"]))
            dtype = np.dtype(entry["dtype"]).newbyteorder("<")
            array = np.frombuffer(data, dtype, count, start + entry["offset"])
            value = array.reshape(entry["shape"])
            *parents, last = entry["key"].split(".")
            target = snapshot
            for key in parents:
                target = target.setdefault(key, {})
            target[last] = (
                value.astype(bool).tolist() if entry["dtype"] == "uint8" else value.tolist()
            )
    except (ValueError, KeyError, TypeError) as exc:
        raise InputDataError(f"not a SwarmPaint snapshot frame: {exc}") from exc
    return snapshot


def read_message(message: str | bytes) -> dict[str, Any]:
    """A message from the operator server as a dict: a binary snapshot frame or JSON text."""
    if isinstance(message, bytes | bytearray | memoryview):
        return decode_frame(bytes(message))
    result: dict[str, Any] = json.loads(message)
    return result


def same_value(a: Any, b: Any) -> bool:
    """True when two snapshot values (dicts, lists, numpy arrays, numbers) hold the same data.

    Lists of plain numbers compare in C; arrays through numpy (a 5 000-point path as a list
    of pairs: about 0.04 ms on a 2-core machine).
    """
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.shape(a) == np.shape(b) and np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return False
        try:
            return bool(a == b)
        except ValueError:
            return all(same_value(x, y) for x, y in zip(a, b, strict=True))
    return bool(type(a) is type(b) and a == b)


def _bounded_int(literal: str) -> int:
    if len(literal.lstrip("-")) > MAX_INT_DIGITS:
        raise InputDataError(
            f"action holds an integer of {len(literal)} digits; at most {MAX_INT_DIGITS} allowed"
        )
    return int(literal)


def decode_message(text: str | None, data: bytes | None) -> Any:
    """The JSON value of one WebSocket message; InputDataError for anything but bounded JSON text."""
    if text is None:
        raise InputDataError(
            f"binary WebSocket frames ({len(data or b'')} bytes) are not accepted: "
            "send actions as JSON text"
        )
    if len(text.encode("utf-8", "surrogatepass")) > MAX_MESSAGE_BYTES:
        raise InputDataError(
            f"action message is larger than {MAX_MESSAGE_BYTES} bytes: no action needs that "
            f"much (the largest, a mouse path, holds at most {MAX_PATH_POINTS} points)"
        )
    try:
        return json.loads(text, parse_int=_bounded_int)
    except json.JSONDecodeError as exc:
        raise InputDataError(f"action is not valid JSON: {exc}") from exc
    except RecursionError as exc:
        raise InputDataError("action is nested too deeply to be an action") from exc


def parse_action(text: str | bytes) -> dict[str, Any]:
    """Decode and validate one action message from a page; raises InputDataError when malformed."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputDataError(f"action is not UTF-8 text: {exc}") from exc
    return validate_action(decode_message(text, None))


def validate_action(message: Any) -> dict[str, Any]:
    """A decoded message as a normalized action (or :data:`ACK`); InputDataError otherwise."""
    kind = message.get("type") if isinstance(message, dict) else None
    if kind == ACK["type"]:
        return dict(ACK)
    if not isinstance(kind, str) or kind not in ACTION_TYPES + STUDY_ACTION_TYPES:
        shown = _short(kind) if isinstance(message, dict) else type(message).__name__
        raise InputDataError(
            f"unknown action {shown}; expected an object with type one of "
            f"{', '.join(ACTION_TYPES + STUDY_ACTION_TYPES)}"
        )
    if kind == "mouse_path":
        return {"type": "mouse_path", "points_px": _path_points(message.get("points_px"))}
    if kind == "calibrate":
        return {"type": "calibrate", "gestures": _calibration_gestures(message.get("gestures"))}
    if kind == "study_answers":
        return {
            "type": kind,
            "condition": _study_text(message.get("condition"), "study_answers.condition"),
            "answers": _study_answers(message.get("answers")),
        }
    return {"type": kind}


def reply_to(
    text: str | None, data: bytes | None, study_running: bool = False
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """The reply to one WebSocket message and the action it carries (None when refused).

    Never raises for any message content: every malformed message gets ``ok: false`` and a
    one-line reason of at most :data:`MAX_REASON_CHARS` characters. An acknowledgement gets no
    reply (``None, ACK``): the next snapshot answers it. Study actions are refused unless
    ``study_running`` (the latest snapshot's ``study`` is not null).
    """
    try:
        action = validate_action(decode_message(text, data))
        if action["type"] in STUDY_ACTION_TYPES and not study_running:
            raise InputDataError(
                f"no study is running: {action['type']} is accepted only in study mode "
                "(swarmpaint study run)"
            )
    except InputDataError as exc:
        reason = str(exc)
        if len(reason) > MAX_REASON_CHARS:
            reason = reason[: MAX_REASON_CHARS - 1] + "…"
        return {"type": "action_result", "ok": False, "reason": reason}, None
    if action == ACK:
        return None, action
    return {"type": "action_result", "ok": True, "action": action["type"]}, action


def _short(value: Any) -> str:
    if isinstance(value, str):
        return repr(value if len(value) <= 40 else value[:40] + "…")
    return "missing" if value is None else f"of type {type(value).__name__}"


def _calibration_gestures(names: Any) -> list[str]:
    """``calibrate.gestures``: the command gestures to calibrate (default: all eight)."""
    if names is None:
        return [g.value for g in COMMAND_GESTURES]
    try:
        return [g.value for g in command_gestures(names)]
    except ValueError as exc:
        raise InputDataError(f"calibrate.gestures: {exc}") from None


def _path_points(points: Any) -> list[list[float]]:
    """Mouse path points as a list of ``[x_px, y_px, t_s]`` with finite numbers and rising time."""
    if not isinstance(points, list) or not 2 <= len(points) <= MAX_PATH_POINTS:
        raise InputDataError(
            f"mouse_path.points_px must be a list of 2 to {MAX_PATH_POINTS} [x_px, y_px, t_s] points"
        )
    for k, point in enumerate(points):
        if not isinstance(point, list) or len(point) != 3:
            raise InputDataError(
                f"mouse_path.points_px[{k}] must be [x_px, y_px, t_s] (shape (n, 3)), "
                f"got {_short(point) if not isinstance(point, list) else f'{len(point)} values'}"
            )
        for v in point:
            if type(v) is not int and type(v) is not float:
                raise InputDataError(
                    f"mouse_path.points_px[{k}] holds a non-numeric value {_short(v)}: "
                    "use plain numbers (not strings or true/false)"
                )
    arr = np.asarray(points, dtype=float)
    if not np.isfinite(arr).all():
        raise InputDataError("mouse_path.points_px holds NaN or infinite values")
    if np.any(np.diff(arr[:, 2]) < 0):
        raise InputDataError("mouse_path.points_px times t_s must not decrease")
    result: list[list[float]] = arr.tolist()
    return result


def _study_text(value: Any, where: str, empty: bool = False) -> str:
    """A string of at most :data:`MAX_STUDY_TEXT_CHARS` characters (non-empty unless ``empty``)."""
    if not isinstance(value, str) or not (value or empty):
        raise InputDataError(f"{where} must be non-empty text, got {_short(value)}")
    if len(value) > MAX_STUDY_TEXT_CHARS:
        raise InputDataError(
            f"{where} is {len(value)} characters long; at most {MAX_STUDY_TEXT_CHARS} allowed"
        )
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InputDataError(
            f"{where} holds half of a character (a lone UTF-16 surrogate at position "
            f"{exc.start}, e.g. a cut emoji); send whole characters"
        ) from None
    return value


def _study_answers(answers: Any) -> dict[str, Any]:
    """``study_answers.answers``: an object of questionnaire ids to text or to an object of
    answer ids to numbers (ratings) or text (choices); numbers become floats."""
    where = "study_answers.answers"
    entries = _study_object(answers, where)
    out: dict[str, Any] = {}
    for key, value in entries.items():
        inner = f"{where}.{_study_text(key, f'{where} key')[:40]}"
        if isinstance(value, str):
            out[key] = _study_text(value, inner, empty=True)
        elif isinstance(value, dict):
            out[key] = {
                _study_text(k, f"{inner} key"): _study_value(v, f"{inner}.{k[:40]}")
                for k, v in _study_object(value, inner).items()
            }
        else:
            raise InputDataError(
                f"{inner} must be text or an object of answers, got {_short(value)}"
            )
    return out


def _study_object(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputDataError(f"{where} must be an object, got {_short(value)}")
    if len(value) > MAX_STUDY_ENTRIES:
        raise InputDataError(
            f"{where} holds {len(value)} entries; at most {MAX_STUDY_ENTRIES} allowed"
        )
    return value


def _study_value(value: Any, where: str) -> float | str:
    """One answer: a finite number (as a float) or a non-empty string."""
    if isinstance(value, str):
        return _study_text(value, where)
    if type(value) is not int and type(value) is not float:
        got = "nothing" if value is None else f"a value {_short(value)}"  # of type bool, ...
        raise InputDataError(f"{where} must be a number or text, got {got}")
    if not math.isfinite(value):
        raise InputDataError(f"{where} must be a finite number")
    return float(value)
