"""Messages between the operator server and its pages: snapshot encoding and action validation.

Snapshots (server -> page) are plain dicts that may hold numpy arrays and non-finite floats; they are
encoded as strict JSON (``NaN`` and infinities become ``null``, which browsers can parse). Actions
(page -> server) are checked against the closed set of the operator screen (paper III.A: take off,
land, emergency land, and the mouse-drawn path that the paper uses as the baseline input) and
normalized, so that the session layer only ever sees well-formed actions.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from swarmpaint.errors import InputDataError

ACTION_TYPES: tuple[str, ...] = ("take_off", "land", "emergency_land", "mouse_path", "clear_path")
MAX_PATH_POINTS = 20000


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


def parse_action(text: str | bytes) -> dict[str, Any]:
    """Decode and validate one action message from a page; raises InputDataError when malformed."""
    try:
        message = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputDataError(f"action is not valid JSON: {exc}") from exc
    if not isinstance(message, dict) or message.get("type") not in ACTION_TYPES:
        kind = message.get("type") if isinstance(message, dict) else type(message).__name__
        raise InputDataError(
            f"unknown action {kind!r}; expected an object with type one of {', '.join(ACTION_TYPES)}"
        )
    if message["type"] == "mouse_path":
        return {"type": "mouse_path", "points_px": _path_points(message.get("points_px"))}
    return {"type": message["type"]}


def _path_points(points: Any) -> list[list[float]]:
    """Mouse path points as a list of ``[x_px, y_px, t_s]`` with finite numbers and rising time."""
    if not isinstance(points, list) or not 2 <= len(points) <= MAX_PATH_POINTS:
        raise InputDataError(
            f"mouse_path.points_px must be a list of 2 to {MAX_PATH_POINTS} [x_px, y_px, t_s] points"
        )
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputDataError(f"mouse_path.points_px holds a non-numeric point: {exc}") from exc
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputDataError(
            f"mouse_path.points_px must have shape (n, 3) [x_px, y_px, t_s], got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise InputDataError("mouse_path.points_px holds NaN or infinite values")
    if np.any(np.diff(arr[:, 2]) < 0):
        raise InputDataError("mouse_path.points_px times t_s must not decrease")
    result: list[list[float]] = arr.tolist()
    return result
