"""CRTP framing as cflib's UDP link carries it: ports, the header byte, and which packets are streamed.

One CRTP packet per UDP datagram: byte 0 the header (port in the high nibble, two reserved bits
set, channel in the low two bits), then up to 30 bytes of payload.
"""

from __future__ import annotations

PORT_CONSOLE = 0x0
PORT_PARAM = 0x2
PORT_COMMANDER = 0x3
PORT_MEM = 0x4
PORT_LOG = 0x5
PORT_LOCALIZATION = 0x6
PORT_GENERIC = 0x7
PORT_HIGH_LEVEL = 0x8
PORT_SUPERVISOR = 0x9
PORT_PLATFORM = 0xD
PORT_LINK = 0xF

NULL_CHANNEL = 3
"""Port 15 channel 3 (header 0xFF): the null packet cflib's UDP scan probes with."""
MAX_PAYLOAD_BYTES = 30

LOC_EMERGENCY_STOP = 3
LOC_EMERGENCY_STOP_WATCHDOG = 4
LOC_EXT_POSE = 8
LOC_EXT_POSE_PACKED = 9
"""Packet types of the localization port's generic channel (1)."""

Reply = tuple[int, int, bytes]
"""(port, channel, payload) of a packet the firmware sends."""


def header(port: int, channel: int) -> int:
    """The CRTP header byte: port, the two reserved bits set (as cflib and the firmware), channel."""
    return ((port & 0x0F) << 4) | 0x0C | (channel & 0x03)


def split_header(byte: int) -> tuple[int, int]:
    """(port, channel) of a header byte."""
    return (byte & 0xF0) >> 4, byte & 0x03


def is_streamed(port: int, channel: int, payload: bytes) -> bool:
    """True for packets sent as a stream, which a lossy link may drop without stalling cflib.

    Streamed: setpoints (ports 3 and 7 channel 0), external positions and poses, link pings and
    their echoes, log data. Everything else is a request cflib waits for (its UDP driver never
    resends) or a one-shot command (high-level commander, arming, notify-stop, emergency stop);
    those ride the radio's acknowledged retransmission on a real link, so they are never lost.
    """
    if port == PORT_COMMANDER or (port == PORT_GENERIC and channel == 0):
        return True
    if port == PORT_LOCALIZATION:
        return channel == 0 or (bool(payload) and payload[0] in (LOC_EXT_POSE, LOC_EXT_POSE_PACKED))
    if port == PORT_LINK:
        return channel == 0
    return port == PORT_LOG and channel == 2
