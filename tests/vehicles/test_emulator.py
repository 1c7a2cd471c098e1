"""The Crazyflie emulator against the real cflib 0.1.34 over real UDP on 127.0.0.1.

Nothing of cflib is patched: each test connects as a user's script would (``SyncCrazyflie``,
``Swarm``, ``SyncLogger``, ``LogConfig``, ``param``, ``commander``, ``high_level_commander``).
Tests poll conditions with generous timeouts; none sleeps a fixed time before asserting and none
asserts a duration (what waits for time waits on the emulator's own clock).
"""

from __future__ import annotations

import logging
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import cflib.crtp
import numpy as np
import pytest
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.swarm import CachedCfFactory, Swarm
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.crazyflie.syncLogger import SyncLogger

from swarmpaint.config import Config, VehicleConfig
from swarmpaint.errors import ConfigError, DeviceError, InputDataError
from swarmpaint.vehicles.emulator import CrazyflieEmulator, EmulatorFaults

CFG = Config(vehicle=VehicleConfig(disturbance_mps2=0.0))
TIMEOUT_S = 20.0
STREAM_PERIOD_S = 0.02


@pytest.fixture(scope="module", autouse=True)
def _drivers() -> None:
    cflib.crtp.init_drivers()


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = TIMEOUT_S) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.01)


def wait_emulated(emu: CrazyflieEmulator, seconds: float) -> None:
    """Let ``seconds`` of the emulator's own time pass."""
    end_s = emu.true_state().time_s + seconds
    wait_for(lambda: emu.true_state().time_s >= end_s, f"{seconds} s of emulated time")


@contextmanager
def connected(uri: str, cache: Path) -> Iterator[Crazyflie]:
    """A fully connected Crazyflie (TOCs and every parameter value downloaded)."""
    cf = Crazyflie(rw_cache=str(cache))
    with SyncCrazyflie(uri, cf=cf) as scf:
        scf.wait_for_params()
        yield cf


class Streamer:
    """Streams one setpoint (set by the test) from a thread, as a flight controller would."""

    def __init__(self, send: Callable[[], None]) -> None:
        self.send = send
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.send()
            time.sleep(STREAM_PERIOD_S)

    def __enter__(self) -> Streamer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def full_state_to(cf: Crazyflie, target: np.ndarray) -> Callable[[], None]:
    """A sender of the full-state setpoint that holds ``target`` (m)."""
    return lambda: cf.commander.send_full_state_setpoint(
        list(target), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], 0.0, 0.0, 0.0
    )


def position(emu: CrazyflieEmulator, i: int = 0) -> np.ndarray:
    """Drone ``i``'s true position [m]."""
    return emu.true_state().positions_m[i]


@pytest.fixture
def emu() -> Iterator[CrazyflieEmulator]:
    with CrazyflieEmulator(1, CFG, base_port=0) as emulator:
        yield emulator


@pytest.mark.slow
def test_three_drones_connect_in_parallel_with_no_cflib_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="cflib")
    with (
        CrazyflieEmulator(3, CFG, base_port=0) as emu,
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        cfs: list[Crazyflie] = []
        with Swarm(emu.uris, factory=CachedCfFactory(rw_cache=str(tmp_path))) as swarm:
            swarm.parallel_safe(lambda scf: (scf.wait_for_params(), cfs.append(scf.cf)))
            assert len(cfs) == 3
            assert all(cf.platform.get_protocol_version() == 12 for cf in cfs)
            for cf in cfs:
                assert float(cf.param.get_value("pm.lowVoltage")) == pytest.approx(3.2)
                assert int(cf.param.get_value("firmware.modified")) == 0
                assert cf.log.toc.get_element_by_complete_name("stateEstimate.x").ctype == "float"
                assert cf.log.toc.get_element_by_complete_name("pm.state").ctype == "int8_t"
                assert cf.mem.nbr_of_mems == 0
        assert [emu.stats(i).packets_in > 0 for i in range(3)] == [True] * 3
    cflib_warnings = [w for w in caught if "cflib" in w.filename]
    assert not cflib_warnings, [str(w.message) for w in cflib_warnings]
    assert not [r for r in caplog.records if r.name.startswith("cflib")], caplog.text


def test_second_connection_takes_the_tables_from_the_cache(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    with connected(emu.uris[0], tmp_path):
        first = emu.stats(0).packets_in
    assert len(list(tmp_path.glob("*.json"))) == 2
    with connected(emu.uris[0], tmp_path) as cf:
        second = emu.stats(0).packets_in - first
        assert cf.param.get_value("stabilizer.estimator") == "0"
        assert cf.log.toc.get_element_by_complete_name("kalman.varPX") is not None
    n_items = 34
    assert second < first - n_items + 10


def test_scan_finds_an_emulator_on_the_first_scanned_port() -> None:
    try:
        emulator = CrazyflieEmulator(1, CFG, base_port=19850)
        emulator.open()
    except DeviceError as exc:
        pytest.skip(f"UDP port 19850 is taken on this machine: {exc}")
    with emulator:
        found = [uri for uri, _ in cflib.crtp.scan_interfaces()]
    assert "udp://127.0.0.1:19850" in found


def test_log_block_at_100_hz_arrives_at_100_hz_by_its_timestamps(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    config = LogConfig(name="pose", period_in_ms=10)
    for name in ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z", "pm.vbat", "radio.rssi"):
        config.add_variable(name)
    stamps_ms: list[int] = []
    with connected(emu.uris[0], tmp_path) as cf, SyncLogger(cf, config) as logger:
        for stamp_ms, values, _ in logger:
            stamps_ms.append(stamp_ms)
            data = values
            if len(stamps_ms) == 101:
                break
    gaps_ms = np.diff(stamps_ms)
    assert np.median(gaps_ms) == 10
    assert 100 / ((stamps_ms[-1] - stamps_ms[0]) / 1000.0) == pytest.approx(100.0, rel=0.02)
    start = position(emu)
    assert data["stateEstimate.x"] == pytest.approx(start[0], abs=1e-6)
    assert data["pm.vbat"] == pytest.approx(4.15, abs=1e-6)
    assert data["radio.rssi"] == 35


def test_log_block_over_26_bytes_is_refused_by_cflib_and_by_the_firmware(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    too_big = LogConfig(name="big", period_in_ms=100)
    for name in ("x", "y", "z", "vx", "vy", "vz", "roll"):
        too_big.add_variable(f"stateEstimate.{name}", "float")
    with connected(emu.uris[0], tmp_path) as cf, pytest.raises(AttributeError, match="too large"):
        cf.log.add_config(too_big)


def test_parameter_write_then_read_back_on_a_new_connection(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    with connected(emu.uris[0], tmp_path) as cf:
        cf.param.set_value("locSrv.extPosStdDev", 0.005)
        cf.param.set_value("stabilizer.estimator", 2)
        cf.param.set_value("stabilizer.controller", 2)
        wait_for(lambda: cf.param.get_value("stabilizer.controller") == "2", "the write reply")
        with pytest.raises(AttributeError, match="read-only"):
            cf.param.set_value("firmware.revision0", 1)
    with connected(emu.uris[0], tmp_path) as cf:
        assert float(cf.param.get_value("locSrv.extPosStdDev")) == pytest.approx(0.005)
        assert cf.param.get_value("stabilizer.estimator") == "2"
        assert cf.param.get_value("stabilizer.controller") == "2"


@pytest.mark.slow
def test_reset_estimation_raises_the_variances_then_they_converge(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    config = LogConfig(name="variance", period_in_ms=50)
    for axis in "XYZ":
        config.add_variable(f"kalman.varP{axis}", "float")
    with connected(emu.uris[0], tmp_path) as cf:
        wait_emulated(emu, 1.5)
        with SyncLogger(cf, config) as logger:
            before = next(iter(logger))[1]["kalman.varPX"]
            cf.param.set_value("kalman.resetEstimation", 1)
            seen = []
            for _, data, _ in logger:
                seen.append(max(data.values()))
                if seen[-1] < 1e-3 and max(seen) > 0.1:
                    break
    assert before < 1e-3
    assert max(seen) > 0.1
    assert seen[-1] < 1e-3


@pytest.mark.slow
def test_full_state_setpoints_lift_a_drone_to_1_m_and_hold_it(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    target = position(emu) + np.array([0.0, 0.0, 1.0])
    with connected(emu.uris[0], tmp_path) as cf:
        cf.supervisor.send_arming_request(True)
        with Streamer(full_state_to(cf, target)):
            wait_for(lambda: abs(position(emu)[2] - 1.0) < 0.02, "the drone at 1 m")
            held = []
            end_s = emu.true_state().time_s + 1.5
            while (state := emu.true_state()).time_s < end_s:
                held.append(state.positions_m[0].copy())
                time.sleep(0.01)
        stats = emu.stats(0)
    assert stats.mode == "low-level"
    assert stats.setpoints > 50
    assert np.max(np.linalg.norm(np.array(held) - target, axis=1)) < 0.05


@pytest.mark.slow
def test_without_setpoints_the_drone_lands_itself_and_stops_its_motors(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    start = position(emu)
    target = start + np.array([0.0, 0.0, 1.0])
    with connected(emu.uris[0], tmp_path) as cf:
        cf.supervisor.send_arming_request(True)
        with Streamer(full_state_to(cf, target)):
            wait_for(lambda: abs(position(emu)[2] - 1.0) < 0.02, "the drone at 1 m")
        wait_for(lambda: emu.stats(0).mode == "timeout-landing", "the timeout landing")
        descent = []
        while emu.stats(0).mode == "timeout-landing":
            state = emu.true_state()
            if 0.2 < state.positions_m[0, 2] < 0.8:
                descent.append(state.velocities_mps[0, 2])
            time.sleep(0.01)
        wait_for(lambda: not emu.stats(0).motors_on, "the motors off")
        stats = emu.stats(0)
    assert stats.mode == "stopped"
    assert position(emu)[2] == 0.0
    assert np.linalg.norm(position(emu)[:2] - start[:2]) < 0.05
    assert np.median(descent) == pytest.approx(-0.3, abs=0.03)


@pytest.mark.slow
def test_high_level_take_off_go_to_and_land(tmp_path: Path, emu: CrazyflieEmulator) -> None:
    start = position(emu)
    with connected(emu.uris[0], tmp_path) as cf:
        hl = cf.high_level_commander
        cf.supervisor.send_arming_request(True)
        hl.takeoff(1.0, 1.5)
        wait_for(lambda: abs(position(emu)[2] - 1.0) < 0.03, "the take-off")
        assert emu.stats(0).mode == "high-level"
        hl.go_to(0.5, 0.2, 1.2, 0.0, 1.5)
        wait_for(
            lambda: np.linalg.norm(position(emu) - [0.5, 0.2, 1.2]) < 0.03, "the absolute go-to"
        )
        hl.go_to(-0.3, 0.0, -0.2, 0.0, 1.5, relative=True, linear=True)
        wait_for(
            lambda: np.linalg.norm(position(emu) - [0.2, 0.2, 1.0]) < 0.03, "the relative go-to"
        )
        assert cf.supervisor.is_flying
        hl.land(0.0, 2.0, yaw=None)
        wait_for(lambda: emu.stats(0).mode == "stopped", "the end of the landing")
        stats = emu.stats(0)
        assert not cf.supervisor.is_flying
    assert not stats.motors_on
    assert stats.high_level_commands == 4
    wait_for(lambda: position(emu)[2] == 0.0, "the drone on the floor")
    assert np.linalg.norm(position(emu)[:2] - [0.2, 0.2]) < 0.03
    assert start[2] == 0.0


@pytest.mark.slow
def test_a_drone_flies_only_when_armed(tmp_path: Path, emu: CrazyflieEmulator) -> None:
    with connected(emu.uris[0], tmp_path) as cf:
        assert not cf.supervisor.is_armed
        cf.high_level_commander.takeoff(1.0, 1.0)
        wait_for(lambda: emu.stats(0).high_level_commands == 1, "the take-off command")
        wait_emulated(emu, 1.5)
        assert position(emu)[2] == 0.0
        assert not emu.stats(0).motors_on
        cf.supervisor.send_arming_request(True)
        wait_for(lambda: cf.supervisor.is_armed, "the armed bit")
        wait_for(lambda: abs(position(emu)[2] - 1.0) < 0.03, "the take-off once armed")
        cf.supervisor.send_arming_request(False)
        wait_for(lambda: not emu.stats(0).motors_on, "the motors off on disarming")


@pytest.mark.slow
def test_stop_setpoint_cuts_the_motors_at_once(tmp_path: Path, emu: CrazyflieEmulator) -> None:
    target = position(emu) + np.array([0.0, 0.0, 0.6])
    with connected(emu.uris[0], tmp_path) as cf:
        cf.supervisor.send_arming_request(True)
        with Streamer(full_state_to(cf, target)):
            wait_for(lambda: abs(position(emu)[2] - 0.6) < 0.02, "the drone at 0.6 m")
        cf.commander.send_stop_setpoint()
        wait_for(lambda: not emu.stats(0).motors_on, "the motors off")
        assert emu.stats(0).mode == "stopped"
        fall_mps = []
        while (state := emu.true_state()).positions_m[0, 2] > 0.0:
            fall_mps.append(state.velocities_mps[0, 2])
            time.sleep(0.005)
    assert min(fall_mps) < -1.0


@pytest.mark.slow
def test_with_20_percent_packet_loss_cflib_connects_and_the_drone_flies(tmp_path: Path) -> None:
    faults = EmulatorFaults(packet_loss=0.2, seed=3)
    config = LogConfig(name="z", period_in_ms=10)
    config.add_variable("stateEstimate.z", "float")
    with CrazyflieEmulator(1, CFG, base_port=0, faults=faults) as emu:
        target = position(emu) + np.array([0.0, 0.0, 1.0])
        with connected(emu.uris[0], tmp_path) as cf:
            cf.supervisor.send_arming_request(True)
            with Streamer(full_state_to(cf, target)), SyncLogger(cf, config) as logger:
                stamps = []
                for stamp_ms, data, _ in logger:
                    stamps.append(stamp_ms)
                    if abs(data["stateEstimate.z"] - 1.0) < 0.03 and len(stamps) > 100:
                        break
        stats = emu.stats(0)
    received = len(stamps) / ((stamps[-1] - stamps[0]) / 10 + 1)
    assert received == pytest.approx(0.8, abs=0.1)
    assert stats.dropped_in > 0
    assert stats.dropped_out > 0
    assert stats.dropped_in / (stats.dropped_in + stats.setpoints) == pytest.approx(0.2, abs=0.1)


@pytest.mark.slow
def test_a_dropped_link_goes_silent_and_the_drone_lands_itself(tmp_path: Path) -> None:
    faults = EmulatorFaults(drop_link={1: 1.0})
    config = LogConfig(name="z", period_in_ms=20)
    config.add_variable("stateEstimate.z", "float")
    received: list[float] = []
    config.data_received_cb.add_callback(
        lambda _t, data, _c: received.append(data["stateEstimate.z"])
    )
    with CrazyflieEmulator(2, CFG, base_port=0, faults=faults) as emu:
        target = position(emu, 1) + np.array([0.0, 0.0, 1.0])
        with connected(emu.uris[1], tmp_path) as cf:
            cf.log.add_config(config)
            config.start()
            cf.supervisor.send_arming_request(True)
            with Streamer(full_state_to(cf, target)):
                wait_for(lambda: not emu.stats(1).link_up, "the link to drop")
                silent_from = len(received)
                wait_for(lambda: emu.stats(1).mode == "timeout-landing", "the timeout landing")
                wait_for(lambda: emu.stats(1).mode == "stopped", "the landing's end")
            assert len(received) <= silent_from + 2
            assert max(received) > 0.5
        assert position(emu, 1)[2] == 0.0
        assert not emu.stats(1).motors_on
        assert emu.stats(0).link_up


@pytest.mark.slow
def test_battery_drain_reaches_the_low_power_state(tmp_path: Path) -> None:
    faults = EmulatorFaults(battery_drain_v_per_s=0.2, battery_start_v={0: 3.45})
    config = LogConfig(name="battery", period_in_ms=50)
    config.add_variable("pm.vbat", "float")
    config.add_variable("pm.state", "int8_t")
    with CrazyflieEmulator(1, CFG, base_port=0, faults=faults) as emu:
        target = position(emu) + np.array([0.0, 0.0, 0.5])
        with connected(emu.uris[0], tmp_path) as cf, SyncLogger(cf, config) as logger:
            first = next(iter(logger))[1]
            cf.supervisor.send_arming_request(True)
            with Streamer(full_state_to(cf, target)):
                for _, data, _ in logger:
                    if data["pm.state"] == 3:
                        break
    assert first == {"pm.vbat": pytest.approx(3.45), "pm.state": 0}
    assert 3.2 < data["pm.vbat"] < 3.3


def test_external_positions_and_poses_are_counted_with_their_values(
    tmp_path: Path, emu: CrazyflieEmulator
) -> None:
    with connected(emu.uris[0], tmp_path) as cf:
        for k in range(5):
            cf.extpos.send_extpos(0.1 * k, -0.2, 0.3)
        cf.extpos.send_extpose(1.0, 2.0, 0.5, 0.0, 0.0, 0.38268343, 0.92387953)
        wait_for(lambda: emu.stats(0).extpos == 6, "six external positions")
    stats = emu.stats(0)
    assert stats.last_extpos_m == pytest.approx((1.0, 2.0, 0.5))
    assert stats.last_extpose_quat == pytest.approx((0.0, 0.0, 0.38268343, 0.92387953))


def test_emergency_stop_locks_the_drone(tmp_path: Path, emu: CrazyflieEmulator) -> None:
    with connected(emu.uris[0], tmp_path) as cf:
        cf.supervisor.send_arming_request(True)
        wait_for(lambda: cf.supervisor.is_armed, "the armed bit")
        cf.supervisor.send_emergency_stop()
        wait_for(lambda: emu.stats(0).locked, "the lock")
        cf.supervisor.send_arming_request(True)
        wait_for(lambda: cf.supervisor.is_locked, "the locked bit")
        assert not cf.supervisor.can_be_armed
    assert not emu.stats(0).armed


def test_bad_faults_and_taken_ports_are_refused_with_one_clear_line() -> None:
    with pytest.raises(ConfigError, match="packet_loss"):
        CrazyflieEmulator(1, CFG, base_port=0, faults=EmulatorFaults(packet_loss=1.0)).open()
    with pytest.raises(ConfigError, match="drop_link names drone 3"):
        CrazyflieEmulator(2, CFG, base_port=0, faults=EmulatorFaults(drop_link={3: 1.0})).open()
    with CrazyflieEmulator(1, CFG, base_port=0) as emu:
        port = emu.ports[0]
        with pytest.raises(DeviceError, match=f"UDP 127.0.0.1:{port}.*another --port"):
            CrazyflieEmulator(1, CFG, base_port=port).open()
        with pytest.raises(InputDataError, match="drone index 1"):
            emu.stats(1)
    with pytest.raises(DeviceError, match="not open"):
        emu.true_state()


def test_close_stops_every_thread_and_is_idempotent() -> None:
    emu = CrazyflieEmulator(2, CFG, base_port=0)
    emu.open()
    names = {t.name for t in threading.enumerate()}
    assert {"emulator-receive", "emulator-physics"} <= names
    emu.close()
    emu.close()
    assert not {t.name for t in threading.enumerate()} & {"emulator-receive", "emulator-physics"}


@pytest.mark.slow
def test_injected_latency_delays_every_reply(tmp_path: Path) -> None:
    faults = EmulatorFaults(latency_s=0.05)
    with CrazyflieEmulator(1, CFG, base_port=0, faults=faults) as emu:
        with connected(emu.uris[0], tmp_path) as cf:
            latency = cf.link_statistics.latency
            wait_for(lambda: latency.latency > 0, "a ping's echo")
            # an echo cannot come back sooner than the injected delay
            assert latency.latency >= 50.0
        assert emu.stats(0).packets_out > 0
