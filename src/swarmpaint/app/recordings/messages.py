"""The recorded channels: topic names, versioned JSON encodings of the stages' plain messages.

Every SwarmPaint channel carries JSON (MCAP message encoding ``json``) described by a JSON
schema (schema encoding ``jsonschema``) named ``swarmpaint.<Message>``; the channel's metadata
holds ``swarmpaint.schema_version``. A reader refuses a channel of another version with one clear
line, so a change of an encoding bumps :attr:`ChannelSpec.version`. Floats are written with
Python's shortest round-trip form (landmarks and times come back bit for bit, so a replay is
deterministic); fleet arrays are rounded to :data:`ARRAY_DECIMALS` decimals (micrometres), and
infinities (the separation of a single drone) are written as ``null``.

========================  =========================  ===================================
topic                     schema                     one message per
========================  =========================  ===================================
``/swarmpaint/hands``     ``swarmpaint.HandFrame``   frame the pipeline consumed
``/swarmpaint/gestures``  ``swarmpaint.Gesture``     frame that reached the classifier
``/swarmpaint/commands``  ``swarmpaint.Command``     command executed, refused, ignored
``/swarmpaint/actions``   ``swarmpaint.Action``      operator-screen action applied
``/swarmpaint/fleet``     ``swarmpaint.FleetState``  control tick (fleet after the step)
``/swarmpaint/path``      ``swarmpaint.Path``        change of the path the fleet follows
``/swarmpaint/mode``      ``swarmpaint.Mode``        change of the session's mode
========================  =========================  ===================================
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.app.ticks import OUTCOMES, CommandOutcome, GestureOutput
from swarmpaint.errors import InputDataError
from swarmpaint.perception.recording import frame_from_dict, frame_to_dict
from swarmpaint.perception.types import Frame
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.trajectory.types import TimedPath

ARRAY_DECIMALS = 6
"""Decimals kept of fleet positions, velocities and goals [m, m/s]: micrometres."""
VERSION_KEY = "swarmpaint.schema_version"
"""Channel metadata key holding the channel's encoding version."""

TOPIC_HANDS = "/swarmpaint/hands"
TOPIC_GESTURES = "/swarmpaint/gestures"
TOPIC_COMMANDS = "/swarmpaint/commands"
TOPIC_ACTIONS = "/swarmpaint/actions"
TOPIC_FLEET = "/swarmpaint/fleet"
TOPIC_PATH = "/swarmpaint/path"
TOPIC_MODE = "/swarmpaint/mode"

PHASES = tuple(str(p) for p in FleetPhase)
"""Fleet phases in the order of ``FleetState.phase_index`` (a plottable number)."""


@dataclass(frozen=True)
class HandFrame:
    """A frame as the pipeline consumed it: at loop time ``tick_s``, with its own timestamp."""

    tick_s: float
    """Loop time of the tick that consumed the frame [s] (a replay feeds it at this tick)."""
    frame: Frame


@dataclass(frozen=True)
class OperatorAction:
    """An operator-screen action (button, key, mouse path) applied at loop time ``tick_s``."""

    tick_s: float
    action: dict[str, Any]


@dataclass(frozen=True)
class PathMessage:
    """The path the fleet follows from now on (``path`` None: none), number ``version``."""

    t_s: float
    version: int
    path: TimedPath | None


@dataclass(frozen=True)
class ModeChange:
    """The session's mode from loop time ``t_s`` on (by a command, or by the fleet)."""

    t_s: float
    mode: str


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: its topic, schema name and version, JSON schema and codec."""

    topic: str
    schema_name: str
    version: int
    properties: dict[str, Any]
    """JSON-schema properties of the message object (all required)."""
    encode: Callable[[Any], dict[str, Any]]
    decode: Callable[[dict[str, Any]], Any]
    time_field: str
    """The payload field holding the loop time [s] (the MCAP log time is derived from it)."""

    @property
    def json_schema(self) -> dict[str, Any]:
        """The JSON schema of the channel's messages."""
        return {
            "title": self.schema_name,
            "description": f"SwarmPaint {self.schema_name} version {self.version}",
            "type": "object",
            "properties": self.properties,
            "required": sorted(self.properties),
        }

    def dumps(self, message: Any) -> bytes:
        """The message as compact JSON bytes; :class:`InputDataError` if it holds NaN."""
        try:
            text = json.dumps(self.encode(message), allow_nan=False, separators=(",", ":"))
        except ValueError as exc:
            raise InputDataError(f"{self.topic}: message holds NaN or infinity ({exc})") from None
        return text.encode("utf-8")

    def loads(self, data: bytes) -> Any:
        """The message object of JSON ``data``; :class:`InputDataError` naming the topic if bad."""
        try:
            value = json.loads(data)
            if not isinstance(value, dict):
                raise InputDataError("not a JSON object")
            t_s = value.get(self.time_field)
            if isinstance(t_s, bool) or not isinstance(t_s, int | float) or not math.isfinite(t_s):
                raise InputDataError(
                    f"{self.time_field} = {repr(t_s)[:40]}: expected a finite number"
                )
            return self.decode(value)
        except (ValueError, KeyError, TypeError, OverflowError, InputDataError) as exc:
            raise InputDataError(f"{self.topic}: bad {self.schema_name} message: {exc}") from None


_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}
_POINTS = {"type": "array", "items": {"type": "array", "items": _NUM, "minItems": 3}}


def _rounded(values: npt.ArrayLike) -> list[Any]:
    out: list[Any] = np.round(np.asarray(values, dtype=float), ARRAY_DECIMALS).tolist()
    return out


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _encode_hands(m: HandFrame) -> dict[str, Any]:
    return {"tick_s": float(m.tick_s), **frame_to_dict(m.frame)}


def _decode_hands(v: dict[str, Any]) -> HandFrame:
    return HandFrame(float(v["tick_s"]), frame_from_dict(v))


def _decode_gesture(v: dict[str, Any]) -> GestureOutput:
    return GestureOutput(
        float(v["t_s"]),
        str(v["gesture"]),
        float(v["confidence"]),
        str(v["stable"]),
        float(v["held_s"]),
        bool(v["hand"]),
    )


def _decode_command(v: dict[str, Any]) -> CommandOutcome:
    status = str(v["status"])
    if status not in OUTCOMES:
        raise InputDataError(f"status {status!r} is not one of {', '.join(OUTCOMES)}")
    reason = v.get("reason")
    return CommandOutcome(
        float(v["t_s"]),
        str(v["name"]),
        str(v["source"]),
        str(v["mode"]),
        status,
        None if reason is None else str(reason),
    )


def _plain(value: Any) -> Any:
    """An action's value as JSON data (numpy arrays of a mouse path become lists)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    return value


def _encode_action(m: OperatorAction) -> dict[str, Any]:
    return {"tick_s": float(m.tick_s), "action": _plain(m.action)}


def _decode_action(v: dict[str, Any]) -> OperatorAction:
    action = v["action"]
    if not isinstance(action, dict) or not isinstance(action.get("type"), str):
        raise InputDataError("'action' must be an object with a 'type'")
    return OperatorAction(float(v["tick_s"]), action)


def _encode_fleet(s: FleetState) -> dict[str, Any]:
    airborne = np.asarray(s.airborne, dtype=bool)
    phase = str(s.phase)
    return {
        "time_s": float(s.time_s),
        "phase": phase,
        "phase_index": PHASES.index(phase),
        "positions_m": _rounded(s.positions_m),
        "velocities_mps": _rounded(s.velocities_mps),
        "goals_m": _rounded(s.goals_m),
        "airborne": airborne.tolist(),
        "n_airborne": int(airborne.sum()),
        "min_separation_m": _finite_or_none(s.min_separation_m),
        "path_progress": float(s.path_progress),
        "approaching": bool(s.approaching),
        "withdrawn": None if s.withdrawn is None else np.asarray(s.withdrawn, bool).tolist(),
    }


def _points(value: Any, n: int | None, what: str) -> npt.NDArray[np.float64]:
    p = np.asarray(value, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or (n is not None and p.shape[0] != n):
        raise InputDataError(f"{what} must be {n or 'm'} rows of x, y, z")
    return p


def _decode_fleet(v: dict[str, Any]) -> FleetState:
    positions = _points(v["positions_m"], None, "positions_m")
    n = positions.shape[0]
    sep = v["min_separation_m"]
    withdrawn = v.get("withdrawn")
    return FleetState(
        time_s=float(v["time_s"]),
        phase=FleetPhase(str(v["phase"])),
        positions_m=positions,
        velocities_mps=_points(v["velocities_mps"], n, "velocities_mps"),
        goals_m=_points(v["goals_m"], n, "goals_m"),
        airborne=np.asarray(v["airborne"], dtype=bool).reshape(n),
        min_separation_m=math.inf if sep is None else float(sep),
        path=None,
        path_progress=float(v["path_progress"]),
        approaching=bool(v["approaching"]),
        withdrawn=None if withdrawn is None else np.asarray(withdrawn, dtype=bool).reshape(n),
    )


def _encode_path(m: PathMessage) -> dict[str, Any]:
    path = m.path
    return {
        "t_s": float(m.t_s),
        "version": int(m.version),
        "times_s": [] if path is None else np.asarray(path.t_s, dtype=float).tolist(),
        "points_m": [] if path is None else _rounded(path.points_m),
    }


def _decode_path(v: dict[str, Any]) -> PathMessage:
    times = np.asarray(v["times_s"], dtype=np.float64)
    path = None if times.size == 0 else TimedPath(times, _points(v["points_m"], None, "points_m"))
    return PathMessage(float(v["t_s"]), int(v["version"]), path)


_GESTURE_PROPS = {
    "t_s": _NUM,
    "gesture": _STR,
    "confidence": _NUM,
    "stable": _STR,
    "held_s": _NUM,
    "hand": _BOOL,
}
_COMMAND_PROPS = {
    "t_s": _NUM,
    "name": _STR,
    "source": _STR,
    "mode": _STR,
    "status": {"enum": list(OUTCOMES)},
    "reason": {"type": ["string", "null"]},
}
_HAND = {
    "type": "object",
    "properties": {
        "handedness": {"enum": ["left", "right"]},
        "score": _NUM,
        "width_px": {"type": "integer"},
        "height_px": {"type": "integer"},
        "landmarks": _POINTS,
        "world_m": {"anyOf": [_POINTS, {"type": "null"}]},
    },
}
_FLEET_PROPS = {
    "time_s": _NUM,
    "phase": {"enum": list(PHASES)},
    "phase_index": {"type": "integer", "description": f"index in {list(PHASES)}"},
    "positions_m": _POINTS,
    "velocities_mps": _POINTS,
    "goals_m": _POINTS,
    "airborne": {"type": "array", "items": _BOOL},
    "n_airborne": {"type": "integer"},
    "min_separation_m": _NUM_OR_NULL,
    "path_progress": _NUM,
    "approaching": _BOOL,
    "withdrawn": {"type": ["array", "null"], "items": _BOOL},
}

CHANNELS: dict[str, ChannelSpec] = {
    spec.topic: spec
    for spec in (
        ChannelSpec(
            TOPIC_HANDS,
            "swarmpaint.HandFrame",
            1,
            {"tick_s": _NUM, "t_s": _NUM, "hands": {"type": "array", "items": _HAND}},
            _encode_hands,
            _decode_hands,
            "tick_s",
        ),
        ChannelSpec(
            TOPIC_GESTURES, "swarmpaint.Gesture", 1, _GESTURE_PROPS, asdict, _decode_gesture, "t_s"
        ),
        ChannelSpec(
            TOPIC_COMMANDS, "swarmpaint.Command", 1, _COMMAND_PROPS, asdict, _decode_command, "t_s"
        ),
        ChannelSpec(
            TOPIC_ACTIONS,
            "swarmpaint.Action",
            1,
            {"tick_s": _NUM, "action": {"type": "object"}},
            _encode_action,
            _decode_action,
            "tick_s",
        ),
        ChannelSpec(
            TOPIC_FLEET,
            "swarmpaint.FleetState",
            1,
            _FLEET_PROPS,
            _encode_fleet,
            _decode_fleet,
            "time_s",
        ),
        ChannelSpec(
            TOPIC_PATH,
            "swarmpaint.Path",
            1,
            {
                "t_s": _NUM,
                "version": {"type": "integer"},
                "times_s": {"type": "array", "items": _NUM},
                "points_m": _POINTS,
            },
            _encode_path,
            _decode_path,
            "t_s",
        ),
        ChannelSpec(
            TOPIC_MODE,
            "swarmpaint.Mode",
            1,
            {"t_s": _NUM, "mode": _STR},
            asdict,
            lambda v: ModeChange(float(v["t_s"]), str(v["mode"])),
            "t_s",
        ),
    )
}
"""Every SwarmPaint channel by topic (module docstring)."""


def spec_of(topic: str) -> ChannelSpec:
    """The channel of ``topic``; :class:`InputDataError` for a topic SwarmPaint does not record."""
    try:
        return CHANNELS[topic]
    except KeyError:
        raise InputDataError(
            f"no SwarmPaint channel {topic!r}; the channels are {', '.join(CHANNELS)}"
        ) from None
