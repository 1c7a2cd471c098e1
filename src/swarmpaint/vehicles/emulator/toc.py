"""The emulated Crazyflie's tables of contents: its log variables and parameters, typed as the firmware.

cflib downloads both tables (CRTP ports 5 and 2, "TOC v2": 16-bit ids) and keeps them by their
CRC32. Each entry has the firmware's name, group and type byte; ids are the entries' positions.
The CRC chains the entries as the firmware does (CRC of the previous CRC, the type and the name),
so a changed table gets a new CRC and a client cache never serves a stale one.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

LOG_TYPES: dict[str, tuple[int, str]] = {
    "uint8_t": (0x01, "<B"),
    "uint16_t": (0x02, "<H"),
    "uint32_t": (0x03, "<L"),
    "int8_t": (0x04, "<b"),
    "int16_t": (0x05, "<h"),
    "int32_t": (0x06, "<i"),
    "float": (0x07, "<f"),
    "FP16": (0x08, "<e"),
}
"""Log variable types: C name -> (the firmware's type code, struct format)."""

LOG_FORMATS: dict[int, str] = {code: fmt for code, fmt in LOG_TYPES.values()}
"""Log type code -> struct format (what a log block may fetch a variable as)."""

PARAM_TYPES: dict[str, tuple[int, str]] = {
    "uint8_t": (0x08, "<B"),
    "uint16_t": (0x09, "<H"),
    "uint32_t": (0x0A, "<L"),
    "int8_t": (0x00, "<b"),
    "int16_t": (0x01, "<h"),
    "int32_t": (0x02, "<i"),
    "float": (0x06, "<f"),
}
"""Parameter types: C name -> (the firmware's type byte, struct format)."""

PARAM_READ_ONLY = 0x40
"""Type-byte flag of a read-only parameter (cflib refuses to write it)."""
PARAM_CORE = 0x20
"""Type-byte flag of a core parameter (part of the firmware's stable API)."""

_INT_RANGES = {
    "B": (0, 0xFF),
    "H": (0, 0xFFFF),
    "L": (0, 0xFFFFFFFF),
    "b": (-0x80, 0x7F),
    "h": (-0x8000, 0x7FFF),
    "i": (-0x80000000, 0x7FFFFFFF),
}
_FP16_MAX = 65504.0


@dataclass(frozen=True)
class TocEntry:
    """One log variable or parameter."""

    group: str
    name: str
    ctype: str
    """C type name, a key of LOG_TYPES or PARAM_TYPES."""
    read_only: bool = False
    core: bool = False

    @property
    def full_name(self) -> str:
        """``group.name``, as cflib names it."""
        return f"{self.group}.{self.name}"


@dataclass(frozen=True)
class Toc:
    """A table of contents for one CRTP port: entries by id, and the table's CRC."""

    entries: tuple[TocEntry, ...]
    type_bytes: tuple[int, ...]
    formats: tuple[str, ...]
    crc: int
    param_table: bool

    @classmethod
    def build(cls, entries: Sequence[TocEntry], *, param_table: bool) -> Toc:
        """The table of ``entries`` in this order (their ids); ``param_table`` picks the type codes."""
        types = PARAM_TYPES if param_table else LOG_TYPES
        type_bytes = []
        for entry in entries:
            code = types[entry.ctype][0]
            if param_table:
                code |= (PARAM_READ_ONLY if entry.read_only else 0) | (
                    PARAM_CORE if entry.core else 0
                )
            type_bytes.append(code)
        crc = 0
        for entry, code in zip(entries, type_bytes, strict=True):
            crc = zlib.crc32(struct.pack("<IB", crc, code) + entry.full_name.encode("ascii"))
        return cls(
            entries=tuple(entries),
            type_bytes=tuple(type_bytes),
            formats=tuple(types[e.ctype][1] for e in entries),
            crc=crc,
            param_table=param_table,
        )

    def __len__(self) -> int:
        return len(self.entries)

    def ids(self) -> dict[str, int]:
        """``group.name`` -> id."""
        return {entry.full_name: i for i, entry in enumerate(self.entries)}

    def item_payload(self, ident: int) -> bytes:
        """The TOC item reply after its command byte: id (2 bytes), type, group, NUL, name, NUL."""
        entry = self.entries[ident]
        return (
            struct.pack("<HB", ident, self.type_bytes[ident])
            + entry.group.encode("ascii")
            + b"\0"
            + entry.name.encode("ascii")
            + b"\0"
        )


def pack_value(fmt: str, value: float) -> bytes:
    """``value`` packed as ``fmt`` (a struct format), converted as the firmware's C casts do.

    Integers truncate towards zero and saturate at their type's range (C's cast is undefined out
    of range; saturating keeps a packet well-formed); FP16 saturates at its largest finite value.
    """
    code = fmt[-1]
    if code in _INT_RANGES:
        lo, hi = _INT_RANGES[code]
        number = 0 if not math.isfinite(value) else int(value)
        return struct.pack(fmt, min(hi, max(lo, number)))
    if code == "e" and math.isfinite(value):
        value = min(_FP16_MAX, max(-_FP16_MAX, value))
    return struct.pack(fmt, value)


def unpack_value(fmt: str, data: bytes) -> float | int:
    """The number ``data`` holds as ``fmt``; raises struct.error on a short packet."""
    value: float | int = struct.unpack_from(fmt, data)[0]
    return value


def value_size(fmt: str) -> int:
    """Bytes a value of ``fmt`` takes."""
    return struct.calcsize(fmt)


LOG_VARIABLES: tuple[TocEntry, ...] = (
    TocEntry("stateEstimate", "x", "float"),
    TocEntry("stateEstimate", "y", "float"),
    TocEntry("stateEstimate", "z", "float"),
    TocEntry("stateEstimate", "vx", "float"),
    TocEntry("stateEstimate", "vy", "float"),
    TocEntry("stateEstimate", "vz", "float"),
    TocEntry("stateEstimate", "roll", "float"),
    TocEntry("stateEstimate", "pitch", "float"),
    TocEntry("stateEstimate", "yaw", "float"),
    TocEntry("pm", "vbat", "float"),
    TocEntry("pm", "state", "int8_t"),
    TocEntry("pm", "batteryLevel", "uint8_t"),
    TocEntry("radio", "rssi", "uint8_t"),
    TocEntry("radio", "isConnected", "uint8_t"),
    TocEntry("kalman", "varPX", "float"),
    TocEntry("kalman", "varPY", "float"),
    TocEntry("kalman", "varPZ", "float"),
    TocEntry("supervisor", "info", "uint16_t"),
    TocEntry("locSrv", "x", "float"),
    TocEntry("locSrv", "y", "float"),
    TocEntry("locSrv", "z", "float"),
    TocEntry("ctrltarget", "x", "float"),
    TocEntry("ctrltarget", "y", "float"),
    TocEntry("ctrltarget", "z", "float"),
)
"""The log variables, with the firmware's names and types (units: m, m/s, deg, V, dBm)."""

PARAMETERS: tuple[tuple[TocEntry, float], ...] = (
    (TocEntry("stabilizer", "estimator", "uint8_t", core=True), 0),
    (TocEntry("stabilizer", "controller", "uint8_t", core=True), 0),
    (TocEntry("stabilizer", "stop", "uint8_t", core=True), 0),
    (TocEntry("kalman", "resetEstimation", "uint8_t", core=True), 0),
    (TocEntry("commander", "enHighLevel", "uint8_t", core=True), 0),
    (TocEntry("locSrv", "extPosStdDev", "float", core=True), 0.01),
    (TocEntry("locSrv", "extQuatStdDev", "float", core=True), 4.5e-3),
    (TocEntry("pm", "lowVoltage", "float", core=True), 3.2),
    (TocEntry("pm", "criticalLowVoltage", "float", core=True), 3.0),
    (TocEntry("hlCommander", "vland", "float"), 0.2),
    (TocEntry("firmware", "revision0", "uint32_t", read_only=True, core=True), 0x5A17_7A11),
    (TocEntry("firmware", "revision1", "uint16_t", read_only=True, core=True), 0),
    (TocEntry("firmware", "modified", "uint8_t", read_only=True, core=True), 0),
)
"""The parameters and their boot values. ``stabilizer.estimator`` 0 = auto (1 complementary,
2 Kalman); ``stabilizer.controller`` 0 = auto (1 PID, 2 Mellinger); ``firmware.revision0`` is the
emulator's stand-in for a git hash."""

LOG_TOC = Toc.build(LOG_VARIABLES, param_table=False)
PARAM_TOC = Toc.build([entry for entry, _ in PARAMETERS], param_table=True)


def toc_reply(toc: Toc, payload: bytes) -> bytes:
    """Answer a v2 TOC request: info (count, CRC; for the log table also its 16 blocks and 128
    variables) or one item; an unknown command or id gets the bare command byte back."""
    command = payload[0]
    if command == 3:
        info = struct.pack("<BHI", command, len(toc), toc.crc)
        return info + (b"" if toc.param_table else bytes([16, 128]))
    if command == 2:
        ident = struct.unpack_from("<H", payload, 1)[0]
        if ident < len(toc):
            return bytes([command]) + toc.item_payload(ident)
    return bytes([command])
