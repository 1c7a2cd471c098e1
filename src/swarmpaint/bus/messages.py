"""Bus messages: versioned, compact binary records of the vehicle layer's plain data.

Every message starts with one header, little-endian::

    magic   4 bytes  b"SPB1" (SwarmPaint bus, encoding version 1)
    kind    uint8    1 setpoints, 2 state, 3 stop motors
    seq     uint64   the sender's sequence number (+1 per message on one key)
    t_s     float64  the sender's clock [s] when it was sent
    offset  uint32   the first drone (swarm-wide index) the message is about
    n       uint32   how many drones

then, for ``n`` drones, arrays in drone order: setpoints carry positions ``(n, 3)`` and
velocities ``(n, 3)`` as float64 [m, m/s; world frame] and ``active`` ``(n,)`` as uint8; state
carries positions, velocities, ``airborne`` and ``withdrawn`` ``(n,)`` uint8, then the node's
pre-flight problems as a UTF-8 JSON list of strings (the rest of the message). A stop message has
no body. A message whose magic, kind or length is wrong raises :class:`InputDataError`; receivers
drop it (and count it) rather than apply it.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

MAGIC = b"SPB1"
_HEADER = struct.Struct("<4sBQdII")
MAX_DRONES = 1_000_000
"""Largest ``n`` a message may carry (a corrupted header cannot make a receiver allocate more)."""


class Kind(IntEnum):
    """What a message carries."""

    SETPOINTS = 1
    STATE = 2
    STOP = 3


@dataclass(frozen=True)
class Header:
    """The fields every message has."""

    kind: Kind
    seq: int
    t_s: float
    offset: int
    n: int


@dataclass(frozen=True)
class Setpoints:
    """Targets for drones ``offset .. offset + n - 1`` (flight -> node)."""

    seq: int
    t_s: float
    offset: int
    positions_m: FloatArray
    velocities_mps: FloatArray
    active: BoolArray


@dataclass(frozen=True)
class State:
    """Measured state of drones ``offset .. offset + n - 1`` (node -> flight)."""

    seq: int
    t_s: float
    offset: int
    positions_m: FloatArray
    velocities_mps: FloatArray
    airborne: BoolArray
    withdrawn: BoolArray
    problems: list[str] = field(default_factory=list)


def _header(kind: Kind, seq: int, t_s: float, offset: int, n: int) -> bytes:
    return _HEADER.pack(MAGIC, int(kind), seq, t_s, offset, n)


def encode_setpoints(msg: Setpoints) -> bytes:
    """The bytes of a setpoints message."""
    n = msg.positions_m.shape[0]
    return b"".join(
        (
            _header(Kind.SETPOINTS, msg.seq, msg.t_s, msg.offset, n),
            np.ascontiguousarray(msg.positions_m, "<f8").tobytes(),
            np.ascontiguousarray(msg.velocities_mps, "<f8").tobytes(),
            np.asarray(msg.active, np.uint8).tobytes(),
        )
    )


def encode_state(msg: State) -> bytes:
    """The bytes of a state message."""
    n = msg.positions_m.shape[0]
    return b"".join(
        (
            _header(Kind.STATE, msg.seq, msg.t_s, msg.offset, n),
            np.ascontiguousarray(msg.positions_m, "<f8").tobytes(),
            np.ascontiguousarray(msg.velocities_mps, "<f8").tobytes(),
            np.asarray(msg.airborne, np.uint8).tobytes(),
            np.asarray(msg.withdrawn, np.uint8).tobytes(),
            json.dumps(msg.problems).encode("utf-8"),
        )
    )


def encode_stop(seq: int, t_s: float) -> bytes:
    """The bytes of a stop-motors message."""
    return _header(Kind.STOP, seq, t_s, 0, 0)


def decode_header(data: bytes) -> Header:
    """The header of ``data``; InputDataError when it is not a SwarmPaint bus message."""
    if len(data) < _HEADER.size:
        raise InputDataError(f"bus message of {len(data)} bytes is shorter than its header")
    magic, kind, seq, t_s, offset, n = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise InputDataError(f"bus message starts with {magic!r}, not {MAGIC!r} (encoding 1)")
    if kind not in Kind._value2member_map_ or n > MAX_DRONES:
        raise InputDataError(f"bus message of unknown kind {kind} or for {n} drones")
    return Header(Kind(kind), seq, t_s, offset, n)


def _arrays(
    data: bytes, n: int, body: int, floats: int, flags: int
) -> tuple[list[FloatArray], list[BoolArray], bytes]:
    """``floats`` (n, 3) float64 arrays and ``flags`` (n,) bool arrays after the header."""
    need = _HEADER.size + floats * 24 * n + flags * n
    if len(data) < need or (body == 0 and len(data) != need):
        raise InputDataError(f"bus message for {n} drones has {len(data)} bytes, needs {need}")
    at = _HEADER.size
    vectors = []
    for _ in range(floats):
        vectors.append(np.frombuffer(data, "<f8", 3 * n, at).reshape(n, 3).astype(np.float64))
        at += 24 * n
    masks = []
    for _ in range(flags):
        masks.append(np.frombuffer(data, np.uint8, n, at).astype(bool))
        at += n
    return vectors, masks, data[at:]


def decode_setpoints(data: bytes) -> Setpoints:
    """A setpoints message; InputDataError when malformed."""
    h = decode_header(data)
    if h.kind is not Kind.SETPOINTS:
        raise InputDataError(f"expected a setpoints message, got {h.kind.name.lower()}")
    (p, v), (a,), _ = _arrays(data, h.n, 0, 2, 1)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise InputDataError("bus setpoints hold NaN or infinity")
    return Setpoints(h.seq, h.t_s, h.offset, p, v, a)


def decode_stop(data: bytes) -> Header:
    """A stop-motors message (its header, nothing after it); InputDataError when malformed."""
    h = decode_header(data)
    if h.kind is not Kind.STOP or len(data) != _HEADER.size:
        raise InputDataError(
            f"expected a stop message of {_HEADER.size} bytes, got {h.kind.name.lower()} "
            f"of {len(data)}"
        )
    return h


def decode_state(data: bytes) -> State:
    """A state message; InputDataError when malformed."""
    h = decode_header(data)
    if h.kind is not Kind.STATE:
        raise InputDataError(f"expected a state message, got {h.kind.name.lower()}")
    (p, v), (air, withdrawn), rest = _arrays(data, h.n, 1, 2, 2)
    try:
        problems = json.loads(rest.decode("utf-8")) if rest else []
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise InputDataError("bus state message ends in a problem list that is not JSON") from None
    if not (isinstance(problems, list) and all(isinstance(x, str) for x in problems)):
        raise InputDataError("bus state message's problems are not a list of strings")
    if not (np.isfinite(h.t_s) and np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise InputDataError("bus state holds NaN or infinity")
    return State(h.seq, h.t_s, h.offset, p, v, air, withdrawn, problems)
