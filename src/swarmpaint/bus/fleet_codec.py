"""Fleet state and fleet commands on the bus (flight <-> operator), encoding version 1.

Fleet state (flight -> operator, every control tick) is the header of :mod:`.messages` (kind 4)
followed by positions, velocities and goals ``(n, 3)`` float64, ``airborne`` and ``withdrawn``
``(n,)`` uint8, then a UTF-8 JSON object: ``phase``, ``is_idle``, ``min_separation_m`` (null for
one drone), ``path_progress``, ``approaching``, ``path_version`` and, in the first message after
the path changed and once a second, ``path`` (``{"t_s": [...], "points_m": [[x, y, z], ...]}`` or
null).

Commands (operator -> flight) are Zenoh queries whose payload is a JSON object ``{"v": 1,
"operator": ID, "seq": N, "takeover": false, "name": NAME, "args": {...}}``, ``NAME`` one of
:data:`COMMANDS`; paths travel as ``{"t_s", "points_m"}``, arrays as lists. The reply is ``{"ok":
true}`` or ``{"ok": false, "error": "one line"}``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from swarmpaint.bus.messages import _HEADER, MAGIC
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.swarm.formations import Figure, Layout
from swarmpaint.trajectory.types import TimedPath

FLEET_STATE = 4
MAX_COMMAND_BYTES = 8 * 1024 * 1024
"""Largest command query read [bytes]: a 20 000-slot figure takes about 1.2 MB, while parsing
tens of megabytes would stall the flight process's callbacks for a second."""
"""The header ``kind`` of a fleet state message."""
COMMANDS = (
    "take_off",
    "land",
    "hover",
    "emergency_land",
    "follow_path",
    "go_to_formation",
    "set_formation_pose",
    "heartbeat",
)
"""Fleet calls an operator may make (``heartbeat`` only says it is still there)."""


def encode_fleet_state(
    state: FleetState, seq: int, t_s: float, is_idle: bool, path_version: int, with_path: bool
) -> bytes:
    """The bytes of one fleet state message."""
    n = state.n_drones
    withdrawn = state.withdrawn if state.withdrawn is not None else np.zeros(n, dtype=bool)
    sep = state.min_separation_m
    info: dict[str, Any] = {
        "phase": state.phase.value,
        "is_idle": is_idle,
        "min_separation_m": sep if math.isfinite(sep) else None,
        "path_progress": state.path_progress,
        "approaching": state.approaching,
        "path_version": path_version,
    }
    if with_path:
        info["path"] = path_json(state.path)
    return b"".join(
        (
            _HEADER.pack(MAGIC, FLEET_STATE, seq, t_s, 0, n),
            np.ascontiguousarray(state.positions_m, "<f8").tobytes(),
            np.ascontiguousarray(state.velocities_mps, "<f8").tobytes(),
            np.ascontiguousarray(state.goals_m, "<f8").tobytes(),
            np.asarray(state.airborne, np.uint8).tobytes(),
            np.asarray(withdrawn, np.uint8).tobytes(),
            json.dumps(info).encode("utf-8"),
        )
    )


def decode_fleet_state(data: bytes) -> tuple[int, FleetState, dict[str, Any]]:
    """(seq, state, the JSON part) of a fleet state message; the state's ``path`` is None (the
    caller keeps the newest path it was sent). InputDataError when malformed."""
    if len(data) < _HEADER.size:
        raise InputDataError(f"fleet state message of {len(data)} bytes is shorter than its header")
    magic, kind, seq, t_s, _offset, n = _HEADER.unpack_from(data)
    if magic != MAGIC or kind != FLEET_STATE:
        raise InputDataError(
            f"expected a fleet state message ({MAGIC!r}, kind 4), got {magic!r}, {kind}"
        )
    need = _HEADER.size + 72 * n + 2 * n
    if len(data) < need:
        raise InputDataError(f"fleet state for {n} drones has {len(data)} bytes, needs {need}")
    at = _HEADER.size
    vectors = []
    for _ in range(3):
        vectors.append(np.frombuffer(data, "<f8", 3 * n, at).reshape(n, 3).astype(np.float64))
        at += 24 * n
    airborne = np.frombuffer(data, np.uint8, n, at).astype(bool)
    withdrawn = np.frombuffer(data, np.uint8, n, at + n).astype(bool)
    try:
        info = json.loads(data[at + 2 * n :].decode("utf-8"))
        phase = FleetPhase(info["phase"])
        sep = info["min_separation_m"]
        state = FleetState(
            time_s=t_s,
            phase=phase,
            positions_m=vectors[0],
            velocities_mps=vectors[1],
            goals_m=vectors[2],
            airborne=airborne,
            min_separation_m=float("inf") if sep is None else float(sep),
            path=None,
            path_progress=float(info["path_progress"]),
            approaching=bool(info["approaching"]),
            withdrawn=withdrawn if withdrawn.any() else None,
        )
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, ValueError, TypeError) as exc:
        raise InputDataError(f"fleet state message with a bad JSON part: {exc}") from None
    return seq, state, info


def path_json(path: TimedPath | None) -> dict[str, Any] | None:
    """A timed path as plain JSON data."""
    if path is None:
        return None
    return {"t_s": np.asarray(path.t_s).tolist(), "points_m": np.asarray(path.points_m).tolist()}


def path_from_json(data: Any) -> TimedPath | None:
    """A timed path from :func:`path_json`'s data; InputDataError when malformed."""
    if data is None:
        return None
    try:
        return TimedPath(
            np.asarray(data["t_s"], dtype=np.float64),
            np.asarray(data["points_m"], dtype=np.float64),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputDataError(f"a path on the bus is malformed: {exc}") from None


def layout_json(shape: Any) -> Any:
    """A formation layout for a command: a shape's name, or a drawn figure's unit slots."""
    if isinstance(shape, Figure):
        return {"figure": shape.unit_m.tolist(), "label": shape.label}
    return None if shape is None else str(shape)


def layout_from_json(data: Any) -> Layout | str:
    """The layout of :func:`layout_json` (a name stays a name; the fleet checks it)."""
    if not isinstance(data, dict):
        return str(data)
    try:
        unit = np.asarray(data["figure"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputDataError(f"formation figure is malformed: {exc}") from exc
    if unit.ndim != 2 or unit.shape[1] != 3 or not np.all(np.isfinite(unit)):
        raise InputDataError(f"formation figure must be finite (n, 3) numbers, got {unit.shape}")
    return Figure(unit, str(data.get("label", "figure")))


def encode_command(
    operator: str, seq: int, name: str, args: dict[str, Any], takeover: bool, instance: str = ""
) -> bytes:
    """The payload of one command query; ``instance`` names the operator process, whose
    commands are numbered from 1."""
    return json.dumps(
        {"v": 1, "operator": operator, "instance": instance, "seq": seq, "takeover": takeover,
         "name": name, "args": args}
    ).encode("utf-8")  # fmt: skip


def decode_command(payload: bytes) -> dict[str, Any]:
    """A command query's fields, checked; InputDataError when malformed."""
    if len(payload) > MAX_COMMAND_BYTES:
        raise InputDataError(
            f"a fleet command of {len(payload)} bytes; at most {MAX_COMMAND_BYTES} are read"
        )
    try:
        cmd = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:  # ValueError: JSON, or a huge integer
        raise InputDataError(f"a fleet command that is not JSON: {exc}") from None
    except RecursionError:
        raise InputDataError("a fleet command nested too deeply to be a command") from None
    if not isinstance(cmd, dict) or cmd.get("v") != 1:
        raise InputDataError("a fleet command of another encoding version (expected v = 1)")
    if cmd.get("name") not in COMMANDS:
        raise InputDataError(
            f"unknown fleet command {cmd.get('name')!r}; known: {', '.join(COMMANDS)}"
        )
    seq = cmd.get("seq")
    if not isinstance(cmd.get("operator"), str) or type(seq) is not int or seq < 1:
        raise InputDataError("a fleet command needs an operator name and a sequence number")
    if not isinstance(cmd.get("instance", ""), str):
        raise InputDataError("a fleet command's instance must be text")
    if not isinstance(cmd.get("args", {}), dict):
        raise InputDataError("a fleet command's args must be an object")
    return cmd
