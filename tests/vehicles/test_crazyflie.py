"""The Crazyflie backend: the real cflib over real UDP to emulated Crazyflies, in real time.

Missions, the demo and faults (a link dropped in flight, packet loss, low battery, motion capture
lost, a drone that never answers) fly through the same fleet as in the simulator. Every wait is
on a condition with a generous timeout; nothing asserts a duration.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.app.cli import main
from swarmpaint.app.mission import fly_mission
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError, FlightError
from swarmpaint.experiments.report import summarize
from swarmpaint.swarm.fleet import Fleet, FleetPhase
from swarmpaint.vehicles.crazyflie import AIRBORNE_ABOVE_M, CrazyflieBackend
from swarmpaint.vehicles.emulator import CrazyflieEmulator, EmulatorFaults

pytestmark = pytest.mark.slow

CFG = Config().replace("zone", size_x_m=4.0, size_y_m=4.0)
DT_S = 1.0 / CFG.swarm.control_rate_hz


@pytest.fixture(autouse=True)
def _table_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """cflib's table cache in a temporary folder, not the user's."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "cache"))


@contextmanager
def emulated(
    n: int, cfg: Config = CFG, **faults: Any
) -> Iterator[tuple[CrazyflieEmulator, Config]]:
    """``n`` emulated Crazyflies and ``cfg`` set to fly them."""
    with CrazyflieEmulator(n, cfg, base_port=0, faults=EmulatorFaults(**faults)) as emulator:
        flying = cfg.replace("crazyflie", uris=emulator.uris).replace(
            "vehicle", backend="crazyflie"
        )
        yield emulator, flying


def _step_until(fleet: Fleet, done: Callable[[], bool], timeout_s: float = 60.0) -> float:
    """Step the fleet until ``done()``; returns the smallest separation seen."""
    least = np.inf
    for _ in range(round(timeout_s / DT_S)):
        if done():
            return least
        least = min(least, fleet.step(DT_S).min_separation_m)
    raise AssertionError(f"not done within {timeout_s} s of fleet time; phase {fleet.phase}")


def _motors_off(emulator: CrazyflieEmulator) -> list[bool]:
    return [not emulator.stats(i).motors_on for i in range(emulator.n_drones)]


def test_the_mission_on_3_emulated_crazyflies_matches_the_simulator() -> None:
    with emulated(3) as (emulator, cfg):
        record, _ = fly_mission(cfg, 3, "square")
        landed = emulator.true_state().positions_m[:, 2]
        assert all(_motors_off(emulator))
    on_crazyflies = summarize(record)
    on_simulator = summarize(fly_mission(CFG, 3, "square")[0])
    assert on_crazyflies["phases_completed"] == ["take_off", "follow_path", "formation", "land"]
    assert on_crazyflies["separation_violations"] == 0
    assert on_crazyflies["geofence_violations"] == 0
    assert np.all(landed < AIRBORNE_ABOVE_M)
    gap_m = abs(on_crazyflies["mean_tracking_error_m"] - on_simulator["mean_tracking_error_m"])
    assert gap_m < 0.02


def test_fly_with_10_emulated_crazyflies_from_the_command_line(tmp_path: Path) -> None:
    config = tmp_path / "zone.toml"
    config.write_text("[zone]\nsize_x_m = 4.0\nsize_y_m = 4.0\n", encoding="utf-8")
    with emulated(10) as (_emulator, cfg):
        out = tmp_path / "fly"
        argv = ["fly", "--config", str(config), "--out", str(out), "--headless"]
        status = main([*argv, "--backend", "crazyflie", "--uris", *cfg.crazyflie.uris])
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert status == 0
    assert report["drones"] == 10
    assert report["phases_completed"] == ["take_off", "follow_path", "formation", "land"]
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0


def test_the_bundled_demo_flies_emulated_crazyflies(tmp_path: Path) -> None:
    with emulated(3) as (_emulator, cfg):
        out = tmp_path / "demo"
        status = main(["demo", "--headless", "--out", str(out), "--uris", *cfg.crazyflie.uris])
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert status == 0
    assert report["phases_completed"][0] == "take_off"
    assert report["phases_completed"][-1] == "land"
    assert "hand_control" in report["phases_completed"]
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0


def test_a_link_dropped_in_formation_leaves_an_obstacle_and_the_drone_lands_itself() -> None:
    cfg = CFG.replace("swarm", on_drone_lost="continue")
    with emulated(4, cfg, drop_link={1: 4.0}) as (emulator, flying):
        backend = CrazyflieBackend(flying)
        with Fleet(backend, flying) as fleet:
            fleet.take_off()
            least = _step_until(fleet, lambda: fleet.is_idle)
            fleet.go_to_formation("line", [0.0, 0.0, 1.0], spacing_m=0.6, rotation_rad=0.5)
            lost = lambda: backend.state().withdrawn is not None  # noqa: E731
            least = min(least, _step_until(fleet, lost))
            assert not emulator.stats(1).link_up
            # the others finish the formation around the lost drone, then land
            least = min(least, _step_until(fleet, lambda: fleet.is_idle))
            assert fleet.phase is FleetPhase.FORMATION
            fleet.land()
            least = min(least, _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDED))
        _wait_for(lambda: not emulator.stats(1).motors_on)  # its setpoint timeout lands it
        assert emulator.true_state().positions_m[:, 2].max() < AIRBORNE_ABOVE_M
    assert least >= CFG.swarm.safety_distance_m


def test_a_mission_that_loses_every_drone_stops_there_and_reports_them_lost() -> None:
    with emulated(2, drop_link={0: 4.0, 1: 4.0}) as (emulator, flying):
        record, _ = fly_mission(flying, 2, "square")
        _wait_for(lambda: _motors_off(emulator) == [True, True])  # setpoint timeouts land them
    report = summarize(record)
    assert report["drones_withdrawn"] == 2
    done = report["phases_completed"]  # the phase the links dropped in is not among them
    assert done == ["take_off", "follow_path", "formation", "land"][: len(done)]
    assert "land" not in done  # 4 s of wall time after take-off: a slow machine is further on


def _wait_for(done: Callable[[], bool], timeout_s: float = 30.0) -> None:
    """Wait, bounded, for an emulated drone that flies on its own (no fleet steps the time)."""
    ticks = threading.Event()
    for _ in range(round(timeout_s / 0.05)):
        if done():
            return
        ticks.wait(0.05)
    raise AssertionError(f"not done within {timeout_s} s")


def test_the_mission_completes_with_20_percent_packet_loss() -> None:
    with emulated(3, packet_loss=0.2, seed=3) as (emulator, cfg):
        record, _ = fly_mission(cfg, 3, "square")
        dropped = sum(
            emulator.stats(i).dropped_in + emulator.stats(i).dropped_out for i in range(3)
        )
    report = summarize(record)
    assert dropped > 100
    assert report["phases_completed"] == ["take_off", "follow_path", "formation", "land"]
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0


def test_a_low_battery_in_flight_lands_that_drone_and_the_others_hover() -> None:
    cfg = CFG.replace("crazyflie", min_battery_v=3.4, land_battery_v=3.3)
    faults = {"battery_start_v": {2: 3.45}, "battery_drain_v_per_s": 0.03}
    with emulated(3, cfg, **faults) as (emulator, flying):
        with Fleet(CrazyflieBackend(flying), flying) as fleet:
            fleet.take_off()
            _step_until(fleet, lambda: fleet.state.airborne[2] is np.False_ and fleet.is_idle)
            assert fleet.phase is FleetPhase.HOVERING
            assert fleet.state.airborne[[0, 1]].all()
            assert emulator.stats(2).battery_v < 3.3
            assert emulator.stats(2).high_level_commands >= 1
        assert emulator.true_state().positions_m[:, 2].max() < AIRBORNE_ABOVE_M


def test_motion_capture_lost_in_flight_lands_every_drone() -> None:
    bodies = "cf1(-0.25,-0.25,0,1,0,0,0);cf2(0.25,-0.25,0,1,0,0,0)"
    cfg = CFG.replace("mocap", type="mock", mock_rigid_bodies=bodies)
    with emulated(2, cfg) as (emulator, flying):
        backend = CrazyflieBackend(flying)
        with Fleet(backend, flying) as fleet:
            assert emulator.stats(0).last_extpos_m == pytest.approx((-0.25, -0.25, 0.0))
            assert emulator.stats(1).last_extpose_quat == pytest.approx((0.0, 0.0, 0.0, 1.0))
            fleet.take_off()
            _step_until(fleet, lambda: fleet.is_idle)
            assert backend.mocap is not None
            backend.mocap.stop()  # the system stops streaming
            _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDING)
            _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDED)
        assert all(_motors_off(emulator))


def test_a_drone_the_motion_capture_cannot_see_fails_the_pre_flight_check() -> None:
    cfg = CFG.replace("mocap", type="mock", mock_rigid_bodies="cf1(0,0,0,1,0,0,0)")
    with emulated(2, cfg) as (emulator, flying):
        with Fleet(CrazyflieBackend(flying), flying) as fleet, pytest.raises(FlightError) as err:
            fleet.take_off()
        assert not any(emulator.stats(i).motors_on for i in range(2))
        assert emulator.true_state().positions_m[:, 2].max() == 0.0
    lines = str(err.value).splitlines()
    assert len(lines) == 2
    assert f"{flying.crazyflie.uris[1]}: motion capture does not see rigid body 'cf2'" in lines[1]


def test_a_low_battery_refuses_take_off_naming_the_drone(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with emulated(2, battery_start_v={0: 3.5}) as (emulator, flying):
        with (
            Fleet(CrazyflieBackend(flying), flying) as fleet,
            pytest.raises(FlightError, match=r"battery 3\.50 V is below crazyflie\.min_battery_v"),
        ):
            fleet.take_off()
        assert main(["crazyflie", "check", "--uris", *flying.crazyflie.uris]) == 1
        assert main(["crazyflie", "check", "--uris", flying.crazyflie.uris[1]]) == 0
        assert emulator.true_state().positions_m[:, 2].max() == 0.0
    out = capsys.readouterr().out
    assert f"problem: {flying.crazyflie.uris[0]}: battery 3.50 V" in out
    assert "pre-flight check passed: 1 Crazyflies ready" in out


def test_a_uri_that_never_answers_is_named_and_nothing_takes_off() -> None:
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # bound, never answers
    silent.bind(("127.0.0.1", 0))
    closed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # its port is free again: refused
    closed.bind(("127.0.0.1", 0))
    closed_uri = f"udp://127.0.0.1:{closed.getsockname()[1]}"
    closed.close()
    silent_uri = f"udp://127.0.0.1:{silent.getsockname()[1]}"
    try:
        with emulated(1) as (emulator, flying):
            cfg = flying.replace(
                "crazyflie",
                uris=[*flying.crazyflie.uris, silent_uri, closed_uri],
                connect_timeout_s=1.0,
            )
            with pytest.raises(DeviceError) as err:
                Fleet(CrazyflieBackend(cfg), cfg).open()
            assert not emulator.stats(0).motors_on
            assert emulator.true_state().positions_m[0, 2] == 0.0
    finally:
        silent.close()
    message = str(err.value)
    assert message.startswith("2 of 3 Crazyflies did not connect; nothing took off")
    assert f"{silent_uri}: no answer within crazyflie.connect_timeout_s = 1 s" in message
    assert f"{closed_uri}: " in message
    assert flying.crazyflie.uris[0] not in message


def test_closing_while_airborne_lands_every_drone_and_stops_its_motors() -> None:
    with emulated(2) as (emulator, flying):
        backend = CrazyflieBackend(flying)
        fleet = Fleet(backend, flying)
        fleet.open()
        fleet.take_off()
        _step_until(fleet, lambda: fleet.is_idle)
        backend.close()  # as after a crash of the control loop: no fleet landing first
        assert emulator.true_state().positions_m[:, 2].max() < AIRBORNE_ABOVE_M
        assert all(_motors_off(emulator))


def test_an_emergency_landing_brings_every_drone_down() -> None:
    with emulated(3) as (emulator, flying):
        with Fleet(CrazyflieBackend(flying), flying) as fleet:
            fleet.take_off()
            _step_until(fleet, lambda: fleet.is_idle)
            fleet.emergency_land()
            _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDED)
            fleet.step(DT_S)
        assert all(_motors_off(emulator))
        assert emulator.true_state().positions_m[:, 2].max() < AIRBORNE_ABOVE_M


def test_the_crazyflie_benchmark_times_round_trips_and_streams_to_emulated_drones() -> None:
    from swarmpaint.experiments import bench_crazyflie

    args = argparse.Namespace(samples=20, sizes="2", seconds=1.0, config=None)
    result = bench_crazyflie.run(args)
    trip = result["round_trip"]
    assert trip["sent"] == 20
    assert trip["samples"] >= 15  # each seen by the marker it carried (a late one may miss)
    assert 0 < trip["median_ms"] <= trip["p99_ms"] < 1000
    (streamed,) = result["streaming"]
    assert streamed["drones"] == 2
    assert streamed["ticks"] == 50
    assert 0.0 <= streamed["on_time_share"] <= 1.0
    assert "setpoint -> state round trip" in bench_crazyflie.format_text(result)


@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_flight_lands_every_drone_and_stops_its_motors(
    tmp_path: Path, signal_number: int
) -> None:
    config = tmp_path / "zone.toml"
    config.write_text("[zone]\nsize_x_m = 4.0\nsize_y_m = 4.0\n", encoding="utf-8")
    with emulated(3) as (emulator, flying):
        argv = [sys.executable, "-m", "swarmpaint.app.cli", "fly", "--headless"]
        argv += ["--config", str(config), "--out", str(tmp_path / "fly")]
        child = subprocess.Popen(
            [*argv, "--uris", *flying.crazyflie.uris], stderr=subprocess.PIPE, text=True
        )
        try:
            _wait_for(lambda: emulator.true_state().positions_m[:, 2].min() > 0.5, 60.0)
            child.send_signal(signal_number)
            _, stderr = child.communicate(timeout=60)
        finally:
            child.kill()
        assert emulator.true_state().positions_m[:, 2].max() < AIRBORNE_ABOVE_M
        assert all(_motors_off(emulator))
    assert (
        child.returncode == (130 if signal_number == signal.SIGINT else 2)
        or "interrupted" in stderr
    )
    assert "Traceback" not in stderr
