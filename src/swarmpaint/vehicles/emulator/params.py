"""The emulated Crazyflie's parameters (CRTP port 2), answered as the firmware's ``param_logic.c``.

Channel 0 the table of contents, 1 read (``[id, 0, value]`` or ``[id, ENOENT]``), 2 write (the
written packet echoed; a read-only parameter is silently left alone), 3 misc: set by name (answered
with an errno) and default values (v2, with a status byte).
"""

from __future__ import annotations

import errno
import struct

from swarmpaint.vehicles.emulator.crtp import PORT_PARAM, Reply
from swarmpaint.vehicles.emulator.toc import (
    PARAM_TOC,
    PARAMETERS,
    pack_value,
    toc_reply,
    unpack_value,
)

_MISC_SET_BY_NAME = 0
_MISC_GET_DEFAULT_V2 = 8


class Parameters:
    """Every parameter's value, by the TOC's ids; ``handle`` also returns the names written."""

    def __init__(self) -> None:
        self._values = [float(value) for _, value in PARAMETERS]
        self._ids = PARAM_TOC.ids()

    def value(self, full_name: str) -> float:
        """The value of ``group.name``."""
        return self._values[self._ids[full_name]]

    def set(self, full_name: str, value: float) -> None:
        """Set ``group.name`` from inside the firmware (e.g. a reset flag back to 0)."""
        self._values[self._ids[full_name]] = float(value)

    def handle(self, channel: int, payload: bytes) -> tuple[list[Reply], list[str]]:
        """The replies to one packet, and the names of the parameters it wrote."""
        if channel == 0:
            return [(PORT_PARAM, 0, toc_reply(PARAM_TOC, payload))], []
        if channel == 1:
            return [(PORT_PARAM, 1, self._read(payload))], []
        if channel == 2:
            return self._write(payload)
        return self._misc(payload)

    def _read(self, payload: bytes) -> bytes:
        ident = struct.unpack_from("<H", payload)[0]
        if ident >= len(PARAM_TOC):
            return payload[:2] + bytes([errno.ENOENT])
        return payload[:2] + b"\0" + pack_value(PARAM_TOC.formats[ident], self._values[ident])

    def _write(self, payload: bytes) -> tuple[list[Reply], list[str]]:
        ident = struct.unpack_from("<H", payload)[0]
        if ident >= len(PARAM_TOC):
            return [(PORT_PARAM, 2, payload[:2] + bytes([errno.ENOENT]))], []
        if PARAM_TOC.entries[ident].read_only:
            return [], []
        self._values[ident] = float(unpack_value(PARAM_TOC.formats[ident], payload[2:]))
        return [(PORT_PARAM, 2, payload)], [PARAM_TOC.entries[ident].full_name]

    def _misc(self, payload: bytes) -> tuple[list[Reply], list[str]]:
        command = payload[0]
        if command == _MISC_GET_DEFAULT_V2:
            ident = struct.unpack_from("<H", payload, 1)[0]
            if ident >= len(PARAM_TOC):
                return [(PORT_PARAM, 3, payload[:3] + bytes([errno.ENOENT]))], []
            value = pack_value(PARAM_TOC.formats[ident], PARAMETERS[ident][1])
            return [(PORT_PARAM, 3, payload[:3] + b"\0" + value)], []
        if command == _MISC_SET_BY_NAME:
            group, name, rest = payload[1:].split(b"\0", 2)
            full_name = f"{group.decode('ascii')}.{name.decode('ascii')}"
            result = self._set_by_name(full_name, rest)
            reply = payload[: 3 + len(group) + len(name)] + bytes([result])
            return [(PORT_PARAM, 3, reply)], [full_name] if result == 0 else []
        return [], []

    def _set_by_name(self, full_name: str, rest: bytes) -> int:
        ident = self._ids.get(full_name)
        if ident is None:
            return errno.ENOENT
        if rest[0] != PARAM_TOC.type_bytes[ident] & 0x0F:
            return errno.EINVAL
        if PARAM_TOC.entries[ident].read_only:
            return errno.EACCES
        self._values[ident] = float(unpack_value(PARAM_TOC.formats[ident], rest[1:]))
        return 0
