"""The emulated firmware's parts without sockets: tables, log blocks, setpoint decoding, commander.

Packets are encoded by cflib's own classes (``Commander``, ``HighLevelCommander``) and tables are
decoded by cflib's ``LogTocElement`` / ``ParamTocElement``, so both ends of the wire are the real
library; only time is synthetic.
"""

from __future__ import annotations

import errno
import math
import struct

import numpy as np
import pytest
from cflib.crazyflie.commander import Commander as CflibCommander
from cflib.crazyflie.high_level_commander import HighLevelCommander
from cflib.crazyflie.log import LogTocElement
from cflib.crazyflie.param import ParamTocElement
from cflib.crtp.crtpstack import CRTPPacket
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from swarmpaint.vehicles.emulator.commander import (
    SETPOINT_TIMEOUT_S,
    Commander,
    Mode,
    Trajectory,
    smoothstep7,
)
from swarmpaint.vehicles.emulator.crtp import (
    PORT_LINK,
    PORT_MEM,
    PORT_PARAM,
    PORT_PLATFORM,
    PORT_SUPERVISOR,
    header,
    is_streamed,
    split_header,
)
from swarmpaint.vehicles.emulator.firmware import DroneFirmware
from swarmpaint.vehicles.emulator.logblocks import LogBlocks
from swarmpaint.vehicles.emulator.setpoints import (
    StopSetpoint,
    decode_generic_setpoint,
    decode_high_level,
)
from swarmpaint.vehicles.emulator.toc import LOG_TOC, PARAM_TOC, pack_value, unpack_value

ORIGIN = np.zeros(3)


class _Platform:
    def get_protocol_version(self) -> int:
        return 12


class _Wire:
    """What cflib's Commander classes need of a Crazyflie: somewhere to send packets."""

    def __init__(self) -> None:
        self.platform = _Platform()
        self.packets: list[CRTPPacket] = []

    def send_packet(self, pk: CRTPPacket) -> None:
        self.packets.append(pk)

    @property
    def payload(self) -> bytes:
        return bytes(self.packets[-1].data)


def test_every_table_entry_decodes_in_cflib_as_defined() -> None:
    for toc, element_class in ((LOG_TOC, LogTocElement), (PARAM_TOC, ParamTocElement)):
        for ident, entry in enumerate(toc.entries):
            item = toc.item_payload(ident)
            assert struct.unpack_from("<H", item)[0] == ident
            element = element_class(ident, item[2:])
            assert (element.group, element.name, element.ctype) == (
                entry.group,
                entry.name,
                entry.ctype,
            )
            assert len(item) + 1 <= 30
    read_only = {
        e.full_name
        for i, e in enumerate(PARAM_TOC.entries)
        if ParamTocElement(i, PARAM_TOC.item_payload(i)[2:]).access
    }
    assert read_only == {"firmware.revision0", "firmware.revision1", "firmware.modified"}
    assert LOG_TOC.crc != PARAM_TOC.crc


@given(st.sampled_from(["<B", "<H", "<L", "<b", "<h", "<i"]), st.floats(-1e12, 1e12))
def test_integers_pack_truncated_and_saturated(fmt: str, value: float) -> None:
    bits = struct.calcsize(fmt) * 8
    lo, hi = (0, 2**bits - 1) if fmt[1].isupper() else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    assert unpack_value(fmt, pack_value(fmt, value)) == min(hi, max(lo, int(value)))


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_fp16_packs_every_finite_float_to_a_finite_half(value: float) -> None:
    assert math.isfinite(unpack_value("<e", pack_value("<e", value)))


def _create(blocks: LogBlocks, block_id: int, idents: list[int], fetch: int = 7) -> int:
    args = b"".join(struct.pack("<BH", fetch, i) for i in idents)
    return blocks.control(bytes([6, block_id]) + args, 0.0)[2]


def test_log_blocks_answer_with_the_firmware_errors() -> None:
    blocks = LogBlocks(LOG_TOC)
    assert _create(blocks, 1, [0, 1, 2, 3, 4, 5]) == 0
    assert blocks.control(bytes([7, 1, 7, 6, 0]), 0.0) == bytes([7, 1, errno.E2BIG])
    assert _create(blocks, 1, [0]) == errno.EEXIST
    assert blocks.control(bytes([7, 9, 7, 0, 0]), 0.0)[2] == errno.ENOENT
    assert _create(blocks, 2, [len(LOG_TOC)]) == errno.ENOENT
    assert blocks.control(bytes([3, 9, 1]), 0.0)[2] == errno.ENOENT
    assert blocks.control(bytes([42, 1]), 0.0)[2] == errno.ENOEXEC
    assert blocks.control(bytes([5]), 0.0) == bytes([5, 0, 0])
    for block_id in range(16):
        assert _create(blocks, block_id, [0]) == 0
    assert _create(blocks, 16, [0]) == errno.ENOMEM


def test_log_operations_are_limited_to_128() -> None:
    blocks = LogBlocks(LOG_TOC)
    for block_id in range(12):
        assert _create(blocks, block_id, [12] * 10, fetch=1) == 0
    assert _create(blocks, 12, [12] * 9, fetch=1) == errno.ENOMEM


def test_a_started_block_is_sent_every_period_with_its_timestamp() -> None:
    blocks = LogBlocks(LOG_TOC)
    _create(blocks, 3, [0, 9], fetch=7)
    assert blocks.control(bytes([8, 3]) + struct.pack("<H", 20), 1.0)[2] == 0
    sent = []
    for step in range(1, 21):
        t_s = 1.0 + 0.005 * step
        for packet in blocks.due(t_s, lambda ident: float(ident) + 0.5):
            sent.append(packet)
    assert len(sent) == 5
    stamps = [int.from_bytes(p[1:4], "little") for p in sent]
    assert stamps == [1020, 1040, 1060, 1080, 1100]
    assert sent[0][0] == 3
    assert struct.unpack("<ff", sent[0][4:]) == (0.5, 9.5)
    blocks.control(bytes([4, 3]), 1.1)
    assert blocks.due(2.0, lambda _: 0.0) == []
    blocks.control(bytes([3, 3, 0]), 2.0)
    assert len(blocks.due(2.0, lambda _: 0.0)) == 1
    assert blocks.due(3.0, lambda _: 0.0) == []


def test_cflib_setpoints_decode_to_what_they_ask() -> None:
    wire = _Wire()
    commander = CflibCommander(wire)
    commander.send_stop_setpoint()
    assert isinstance(decode_generic_setpoint(wire.payload), StopSetpoint)
    commander.send_position_setpoint(0.5, -1.0, 1.5, 30.0)
    p, v, follow = decode_generic_setpoint(wire.payload)  # type: ignore[misc]
    assert_allclose(p, [0.5, -1.0, 1.5])
    assert_allclose(v, ORIGIN)
    assert follow == (False, False, False)
    commander.send_velocity_world_setpoint(0.1, 0.2, -0.3, 10.0)
    p, v, follow = decode_generic_setpoint(wire.payload)  # type: ignore[misc]
    assert p is None
    assert_allclose(v, [0.1, 0.2, -0.3], rtol=1e-6)
    assert follow == (True, True, True)
    commander.send_hover_setpoint(0.4, -0.1, 0.0, 0.8)
    p, v, follow = decode_generic_setpoint(wire.payload)  # type: ignore[misc]
    assert p[2] == pytest.approx(0.8)
    assert_allclose(v, [0.4, -0.1, 0.0], rtol=1e-6)
    assert follow == (True, True, False)
    commander.send_zdistance_setpoint(1.0, 2.0, 0.0, 0.5)
    assert decode_generic_setpoint(wire.payload) is None


@given(
    st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3),
    st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3),
)
def test_full_state_setpoints_decode_within_a_millimetre(
    pos: list[float], vel: list[float]
) -> None:
    wire = _Wire()
    CflibCommander(wire).send_full_state_setpoint(pos, vel, [0, 0, 9.8], [0, 0, 0, 1], 0, 0, 0)
    p, v, follow = decode_generic_setpoint(wire.payload)  # type: ignore[misc]
    assert_allclose(p, pos, atol=1e-3)
    assert_allclose(v, vel, atol=1e-3)
    assert follow == (False, False, False)


def test_cflib_high_level_commands_decode_with_and_without_yaw() -> None:
    wire = _Wire()
    hl = HighLevelCommander(wire)
    hl.takeoff(1.2, 2.5, group_mask=3, yaw=None)
    command = decode_high_level(wire.payload)
    assert command is not None
    assert (command.kind, command.group_mask, command.values) == (
        "takeoff",
        3,
        (0, 0, pytest.approx(1.2), 2.5),
    )
    hl.land(0.05, 3.0, yaw=0.5)
    command = decode_high_level(wire.payload)
    assert command is not None
    assert (command.kind, command.values[2:]) == ("land", (pytest.approx(0.05), 3.0))
    hl.go_to(0.5, -0.5, 1.0, 0.0, 2.0, relative=True, linear=True)
    command = decode_high_level(wire.payload)
    assert command is not None
    assert (command.kind, command.relative, command.linear) == ("goto", True, True)
    assert command.values == (0.5, -0.5, 1.0, 2.0)
    hl.stop()
    assert decode_high_level(wire.payload).kind == "stop"  # type: ignore[union-attr]
    hl.set_group_mask(6)
    assert decode_high_level(wire.payload).values == (6.0,)  # type: ignore[union-attr]
    hl.start_trajectory(1)
    assert decode_high_level(wire.payload) is None


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_smoothstep_rises_monotonically_from_rest_to_rest(a: float, b: float) -> None:
    lo, hi = sorted((a, b))
    assert smoothstep7(lo)[0] <= smoothstep7(hi)[0] + 1e-12
    assert smoothstep7(0.0) == (0.0, 0.0)
    assert smoothstep7(1.0) == (1.0, 0.0)
    h = 1e-6
    if h < lo < 1 - h:
        numeric = (smoothstep7(lo + h)[0] - smoothstep7(lo - h)[0]) / (2 * h)
        assert smoothstep7(lo)[1] == pytest.approx(numeric, abs=1e-5)


def test_trajectory_velocity_is_the_derivative_of_its_position() -> None:
    trajectory = Trajectory(1.0, 2.0, np.array([0.0, 0.0, 0.0]), np.array([1.0, -2.0, 1.0]))
    for t_s in np.linspace(1.1, 2.9, 7):
        p_plus, _ = trajectory.evaluate(t_s + 1e-6)
        p_minus, _ = trajectory.evaluate(t_s - 1e-6)
        assert_allclose(trajectory.evaluate(t_s)[1], (p_plus - p_minus) / 2e-6, atol=1e-5)
    assert_allclose(trajectory.evaluate(3.5)[0], [1.0, -2.0, 1.0])
    assert_allclose(trajectory.evaluate(2.0)[0], [0.5, -1.0, 0.5])


def _streaming(commander: Commander, t_s: float, z_m: float = 1.0) -> None:
    commander.low_level(t_s, np.array([0.0, 0.0, z_m]), np.zeros(3), (False,) * 3, ORIGIN)


def test_setpoint_timeout_starts_a_landing_that_ends_with_the_motors_off() -> None:
    commander = Commander()
    _streaming(commander, 0.0)
    at_1m = np.array([0.1, 0.2, 1.0])
    assert commander.row(SETPOINT_TIMEOUT_S - 0.01, at_1m, True)[2]
    assert commander.mode is Mode.LOW_LEVEL
    p, v, motors = commander.row(SETPOINT_TIMEOUT_S + 0.01, at_1m, True)
    assert commander.mode is Mode.TIMEOUT_LANDING
    assert motors
    assert_allclose(v, [0.0, 0.0, -0.3])
    p, _, _ = commander.row(SETPOINT_TIMEOUT_S + 1.01, at_1m, True)
    assert_allclose(p, [0.1, 0.2, 0.7], atol=1e-9)
    on_floor = np.array([0.1, 0.2, 0.0])
    assert commander.row(5.0, on_floor, False)[2]
    assert not commander.row(5.2, on_floor, False)[2]
    assert commander.mode is Mode.STOPPED


def test_notify_stop_hands_over_to_a_high_level_command_or_stops() -> None:
    commander = Commander()
    _streaming(commander, 0.0)
    commander.notify_setpoint_stop(0.1, 0.0)
    assert not commander.row(0.1, np.array([0.0, 0.0, 1.0]), True)[2]
    assert commander.mode is Mode.STOPPED
    _streaming(commander, 1.0)
    commander.notify_setpoint_stop(1.1, 0.2)
    commander.high_level(1.1, np.array([0.0, 0.0, 0.0]), 2.0, np.array([0.0, 0.0, 1.0]), lands=True)
    assert commander.row(1.2, np.array([0.0, 0.0, 1.0]), True)[0][2] == 1.0
    assert commander.mode is Mode.LOW_LEVEL
    p, _, motors = commander.row(2.1, np.array([0.0, 0.0, 1.0]), True)
    assert commander.mode is Mode.HIGH_LEVEL
    assert motors
    assert p[2] == pytest.approx(0.5)
    assert not commander.row(3.2, np.array([0.0, 0.0, 0.01]), True)[2]
    assert commander.mode is Mode.STOPPED


def test_a_high_level_command_waits_for_the_stream_to_time_out() -> None:
    commander = Commander()
    _streaming(commander, 0.0)
    commander.high_level(0.1, np.array([1.0, 0.0, 1.0]), 1.0, np.array([0.0, 0.0, 1.0]))
    assert commander.mode is Mode.LOW_LEVEL
    commander.row(0.6, np.array([0.0, 0.0, 1.0]), True)
    assert commander.mode is Mode.HIGH_LEVEL
    _streaming(commander, 0.7)
    assert commander.trajectory is None


def _firmware() -> DroneFirmware:
    return DroneFirmware(0, np.array([0.5, 0.0, 0.0]), 4.15, 0.0)


def test_link_platform_and_memory_replies() -> None:
    fw = _firmware()
    assert fw.handle(PORT_LINK, 3, b"", 0.0) == [(PORT_LINK, 3, b"")]
    assert header(PORT_LINK, 3) == 0xFF
    assert split_header(0xFF) == (PORT_LINK, 3)
    assert fw.handle(PORT_LINK, 0, b"\x00ping", 0.0) == [(PORT_LINK, 0, b"\x00ping")]
    source = fw.handle(PORT_LINK, 1, b"\x00", 0.0)[0][2]
    assert source.startswith(b"Bitcraze Crazyflie")
    assert len(source) == 30
    assert fw.handle(PORT_PLATFORM, 1, b"\x00", 0.0)[0][2][:2] == bytes([0, 12])
    assert fw.handle(PORT_PLATFORM, 1, b"\x01", 0.0)[0][2] == b"\x012025.02"
    assert fw.handle(PORT_MEM, 0, b"\x01", 0.0) == [(PORT_MEM, 0, b"\x01\x00")]
    assert fw.handle(PORT_SUPERVISOR, 0, b"\x0c", 0.0)[0][2] == struct.pack(
        "<BH", 0x8C, 0b10000000001
    )


def test_parameter_reads_writes_and_defaults_as_the_firmware() -> None:
    fw = _firmware()
    ids = PARAM_TOC.ids()
    low = ids["pm.lowVoltage"]
    reply = fw.handle(PORT_PARAM, 1, struct.pack("<H", low), 0.0)[0][2]
    assert reply[:3] == struct.pack("<HB", low, 0)
    assert struct.unpack("<f", reply[3:])[0] == pytest.approx(3.2)
    assert fw.handle(PORT_PARAM, 1, struct.pack("<H", 999), 0.0)[0][2] == struct.pack(
        "<HB", 999, errno.ENOENT
    )
    write = struct.pack("<Hf", low, 3.4)
    assert fw.handle(PORT_PARAM, 2, write, 0.0) == [(PORT_PARAM, 2, write)]
    revision = ids["firmware.revision0"]
    assert fw.handle(PORT_PARAM, 2, struct.pack("<HL", revision, 1), 0.0) == []
    default = fw.handle(PORT_PARAM, 3, struct.pack("<BH", 8, low), 0.0)[0][2]
    assert struct.unpack("<BHBf", default)[:3] == (8, low, 0)
    assert struct.unpack("<BHBf", default)[3] == pytest.approx(3.2)
    by_name = bytes([0]) + b"pm\0lowVoltage\0" + bytes([6]) + struct.pack("<f", 3.5)
    assert fw.handle(PORT_PARAM, 3, by_name, 0.0)[0][2][-1] == 0
    assert struct.unpack("<f", fw.handle(PORT_PARAM, 1, struct.pack("<H", low), 0.0)[0][2][3:])[
        0
    ] == pytest.approx(3.5)


def test_only_streamed_packets_are_exposed_to_packet_loss() -> None:
    assert is_streamed(7, 0, b"\x06")
    assert is_streamed(3, 0, b"")
    assert is_streamed(6, 0, b"")
    assert is_streamed(6, 1, b"\x08")
    assert is_streamed(5, 2, b"\x01")
    assert is_streamed(15, 0, b"\x00")
    assert not is_streamed(6, 1, b"\x03")
    assert not is_streamed(7, 1, b"\x00")
    assert not is_streamed(8, 0, b"\x07")
    assert not is_streamed(5, 1, b"\x06")
    assert not is_streamed(2, 1, b"\x00\x00")
    assert not is_streamed(9, 1, b"\x01\x01")


@given(st.integers(0, 15), st.integers(0, 3), st.binary(max_size=30))
def test_any_packet_is_answered_or_ignored_never_raised(
    port: int, channel: int, payload: bytes
) -> None:
    fw = _firmware()
    for reply_port, reply_channel, reply in fw.handle(port, channel, payload, 1.0):
        assert 0 <= reply_port <= 15
        assert 0 <= reply_channel <= 3
        assert len(reply) <= 30
    p, v, _ = fw.tick(1.01, 0.005, np.array([0.5, 0.0, 0.0]), np.zeros(3), np.zeros(2), False)
    assert np.all(np.isfinite(p))
    assert np.all(np.isfinite(v))


@pytest.mark.parametrize(
    ("x_m", "duration_s"), [(1e30, 1e-30), (3e38, 1.0), (1.0, 1e-40), (1e6, 0.001)]
)
def test_extreme_high_level_targets_never_give_the_physics_a_non_finite_row(
    x_m: float, duration_s: float
) -> None:
    fw = _firmware()
    fw.handle(PORT_SUPERVISOR, 1, bytes([1, 1]), 0.0)
    fw.handle(8, 0, struct.pack("<BBBBfffff", 12, 0, 0, 0, x_m, 0.0, 1.0, 0.0, duration_s), 0.0)
    for t_s in (0.0, 1e-6, 0.0005, 0.5, 2.0):
        p, v, _ = fw.tick(t_s, 0.005, np.array([0.5, 0.0, 0.0]), np.zeros(3), np.zeros(2), False)
        assert np.all(np.isfinite(p))
        assert np.all(np.isfinite(v))
