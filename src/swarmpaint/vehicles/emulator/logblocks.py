"""The emulated Crazyflie's log blocks (CRTP port 5, control channel 1 and data channel 2).

As the firmware's ``log.c``: a client creates a block of TOC variables (each fetched as a type it
chooses), appends to it, starts it with a period, stops, deletes or resets them all; each command is
answered with ``[command, block id, errno]``. A started block sends ``[id, 3-byte millisecond
timestamp, values...]`` every period. Limits and errors are the firmware's: at most 16 blocks and
128 variables, 26 bytes of values per block (``E2BIG``), ``EEXIST``, ``ENOENT``, ``ENOMEM``,
``ENOEXEC`` for an unknown command.
"""

from __future__ import annotations

import errno
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from swarmpaint.vehicles.emulator.toc import LOG_FORMATS, Toc, pack_value, value_size

MAX_BLOCKS = 16
MAX_OPS = 128
MAX_PAYLOAD_BYTES = 26
"""Values per log packet: 30 bytes of CRTP payload less the block id and the timestamp."""

CMD_DELETE = 2
CMD_START = 3
CMD_STOP = 4
CMD_RESET = 5
CMD_CREATE_V2 = 6
CMD_APPEND_V2 = 7
CMD_START_V2 = 8

_MEMORY_VARIABLE_ID = 0xFFFF
_TIMESTAMP_MASK = 0xFFFFFF


@dataclass
class _Block:
    ops: list[tuple[int, str]] = field(default_factory=list)
    """(TOC id, struct format it is fetched as), in packet order."""
    period_s: float | None = None
    """None: not started."""
    next_due_s: float = math.inf

    @property
    def size(self) -> int:
        return sum(value_size(fmt) for _, fmt in self.ops)


class LogBlocks:
    """All log blocks of one drone. ``value(toc_id)`` reads a variable when a block is sampled."""

    def __init__(self, toc: Toc) -> None:
        self._toc = toc
        self._blocks: dict[int, _Block] = {}

    def control(self, data: bytes, now_s: float) -> bytes:
        """Carry out one control command; the reply payload ``[command, id, errno]``."""
        command = data[0] if data else -1
        block_id = data[1] if len(data) > 1 else 0
        result = self._run(command, block_id, data[2:], now_s)
        return bytes([max(command, 0), block_id, result])

    def _run(self, command: int, block_id: int, args: bytes, now_s: float) -> int:
        if command == CMD_CREATE_V2:
            return self._create(block_id, args)
        if command == CMD_APPEND_V2:
            return self._append(block_id, args)
        if command == CMD_START and args:
            return self._start(block_id, args[0] * 10, now_s)
        if command == CMD_START_V2 and len(args) >= 2:
            return self._start(block_id, struct.unpack_from("<H", args)[0], now_s)
        if command == CMD_STOP:
            return self._stop(block_id)
        if command == CMD_DELETE:
            return 0 if self._blocks.pop(block_id, None) is not None else errno.ENOENT
        if command == CMD_RESET:
            self._blocks.clear()
            return 0
        return errno.ENOEXEC

    def _create(self, block_id: int, args: bytes) -> int:
        if block_id in self._blocks:
            return errno.EEXIST
        if len(self._blocks) >= MAX_BLOCKS:
            return errno.ENOMEM
        self._blocks[block_id] = _Block()
        return self._append(block_id, args)

    def _append(self, block_id: int, args: bytes) -> int:
        """Append ``(fetch type, id)`` triples one by one, as the firmware: an error keeps the ones before."""
        block = self._blocks.get(block_id)
        if block is None:
            return errno.ENOENT
        for offset in range(0, len(args) - 2, 3):
            fetch_type, ident = struct.unpack_from("<BH", args, offset)
            fmt = LOG_FORMATS.get(fetch_type & 0x0F)
            if fmt is None:
                return errno.EINVAL
            if block.size + value_size(fmt) > MAX_PAYLOAD_BYTES:
                return errno.E2BIG
            if self._n_ops() >= MAX_OPS:
                return errno.ENOMEM
            if ident == _MEMORY_VARIABLE_ID or ident >= len(self._toc):
                return errno.ENOENT
            block.ops.append((ident, fmt))
        return 0

    def _start(self, block_id: int, period_ms: int, now_s: float) -> int:
        block = self._blocks.get(block_id)
        if block is None:
            return errno.ENOENT
        block.period_s = period_ms / 1000.0 if period_ms > 0 else 0.0
        block.next_due_s = now_s + block.period_s
        return 0

    def _stop(self, block_id: int) -> int:
        block = self._blocks.get(block_id)
        if block is None:
            return errno.ENOENT
        block.period_s, block.next_due_s = None, math.inf
        return 0

    def _n_ops(self) -> int:
        return sum(len(block.ops) for block in self._blocks.values())

    def next_due_s(self) -> float:
        """When the next block is due [s]; infinity when none runs."""
        return min((block.next_due_s for block in self._blocks.values()), default=math.inf)

    def due(self, now_s: float, value: Callable[[int], float]) -> list[bytes]:
        """Data packets (payloads) of every block due by ``now_s``, stamped with ``now_s`` in ms.

        A block late by more than a period skips what it missed (it never sends a burst).
        """
        packets = []
        stamp = struct.pack("<I", round(now_s * 1000) & _TIMESTAMP_MASK)[:3]
        for block_id, block in self._blocks.items():
            if block.period_s is None or block.next_due_s > now_s + 1e-9:
                continue
            values = b"".join(pack_value(fmt, value(ident)) for ident, fmt in block.ops)
            packets.append(bytes([block_id]) + stamp + values)
            if block.period_s == 0.0:
                block.period_s, block.next_due_s = None, math.inf
                continue
            block.next_due_s += block.period_s
            if block.next_due_s <= now_s:
                block.next_due_s = now_s + block.period_s
        return packets
