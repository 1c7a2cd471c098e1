"""Operator, flight and nodes as separate processes on 127.0.0.1, over the real Zenoh bus."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.app.recordings.replay import ScaledClock, play_fleet
from swarmpaint.bus import fleet_codec
from swarmpaint.bus.remote import RemoteFleet
from swarmpaint.bus.zenoh_session import command_key, open_session
from swarmpaint.config import Config
from swarmpaint.errors import FlightError
from swarmpaint.experiments.make_demo_recording import DEMO_COMMANDS
from swarmpaint.swarm.fleet import FleetPhase
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.clock import SimClock
from swarmpaint.vehicles.emulator import CrazyflieEmulator
from swarmpaint.vehicles.layout import floor_grid

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "swarmpaint.app.cli"]


@pytest.fixture
def bus(tmp_path: Path, endpoint: str) -> tuple[Path, Config]:
    path = tmp_path / "bus.toml"
    toc = tmp_path / "toc"  # cflib's table cache, not the user's
    path.write_text(
        f'[bus]\nendpoint = "{endpoint}"\n[crazyflie]\ntoc_cache_dir = "{toc}"\n', encoding="utf-8"
    )
    return path, Config().replace("bus", endpoint=endpoint)


@contextmanager
def processes(*argvs: list[str]) -> Iterator[list[subprocess.Popen[str]]]:
    children = [subprocess.Popen([*CLI, *a], stderr=subprocess.PIPE, text=True) for a in argvs]
    try:
        yield children
    finally:
        for child in children:
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
        for child in children:
            try:
                child.wait(timeout=90)
            except subprocess.TimeoutExpired:
                child.kill()


def _wait(done: Callable[[], bool], timeout_s: float = 30.0) -> None:
    tick = threading.Event()
    for _ in range(round(timeout_s / 0.02)):
        if done():
            return
        tick.wait(0.02)
    raise AssertionError(f"not done within {timeout_s} s")


def _operator(cfg: Config, name: str, takeover: bool = False) -> RemoteFleet:
    return RemoteFleet(cfg.replace("bus", operator=name, takeover=takeover))


def test_operator_flight_and_two_nodes_fly_the_demo_as_one_process_does(
    bus: tuple[Path, Config], tmp_path: Path
) -> None:
    """Node a flies two simulated drones, node b one emulated Crazyflie over cflib and udp."""
    path, cfg = bus
    conf = ["--config", str(path)]
    grid = floor_grid(3, cfg.zone, cfg.vehicle.floor_spacing_m)
    emulator = CrazyflieEmulator(1, cfg, base_port=0, start_positions_m=grid[2:])
    with (
        emulator,
        processes(
            ["flight", "--backend", "bus", *conf],
            ["node", "--name", "a", "--offset", "0", "--drones", "2", "--swarm-size", "3", *conf],
            ["node", "--name", "b", "--offset", "2", "--uris", *emulator.uris, *conf],
        ),
    ):
        session = tmp_path / "operator.mcap"
        record = ["--record", str(session)]
        operator = subprocess.run(
            [*CLI, "operator", "--headless", "--out", str(tmp_path / "op"), *conf, *record],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert emulator.stats(0).setpoints > 1000  # the Crazyflie flew the demo
        assert emulator.true_state().positions_m[0, 2] < 0.05
    assert operator.returncode == 0, operator.stderr[-2000:]
    assert f"report: {tmp_path / 'op'}/report.json, plots: top_view.png" in operator.stdout
    report = json.loads((tmp_path / "op" / "report.json").read_text(encoding="utf-8"))
    assert report["command_names"] == list(DEMO_COMMANDS)
    assert set(report["phases_completed"]) >= {
        "take_off",
        "draw",
        "fly_path",
        "formation",
        "hand_control",
        "land",
    }
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0
    # the operator's recording re-runs in one process to the same commands
    replay = subprocess.run(
        [*CLI, "replay", str(session), "--headless", "--out", str(tmp_path / "replay")],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert replay.returncode == 0, replay.stdout[-2000:] + replay.stderr[-2000:]


def test_a_silent_operator_leaves_the_swarm_hovering(bus: tuple[Path, Config]) -> None:
    path, cfg = bus
    with processes(["flight", "--config", str(path)]):
        fleet = _operator(cfg, "alice")
        fleet.open()
        fleet.take_off()
        _wait(lambda: fleet.step(0.02).phase is FleetPhase.HOVERING and fleet.is_idle)
        points = [[0.0, -0.4, 1.0], [0.0, 0.4, 1.0]]
        fleet.follow_path(TimedPath(np.array([0.0, 8.0]), np.array(points)), shape="line")
        _wait(lambda: fleet.step(0.02).phase is FleetPhase.FOLLOWING_PATH)
        # alice's process hangs: no heartbeat, no command; the flight holds the swarm
        _wait(lambda: fleet.state.phase is FleetPhase.HOVERING)
        assert fleet.state.airborne.all()
        fleet.close()  # alice is back and leaves: the swarm lands


def test_with_no_operator_left_the_flight_lands_the_swarm(
    bus: tuple[Path, Config], tmp_path: Path
) -> None:
    """The swarm hovered for ever once its only operator was gone: the lost-hand landing lived
    in the operator's process."""
    path, cfg = bus
    quick = tmp_path / "quick.toml"
    bus_table = path.read_text(encoding="utf-8")
    quick.write_text(bus_table.replace("[bus]\n", "[bus]\noperator_land_after_s = 1.0\n"))
    with processes(["flight", "--config", str(quick)]) as (flight,):
        alice, watcher = _operator(cfg, "alice"), _operator(cfg, "watcher")
        alice.open()
        watcher.open()
        alice.take_off()
        _wait(lambda: watcher.step(0.02).phase is FleetPhase.HOVERING)
        alice.close(land=False)  # alice's process ends without a word
        _wait(lambda: watcher.step(0.02).phase is FleetPhase.LANDED, 60.0)
        watcher.close()
        flight.send_signal(signal.SIGTERM)
        _, err = flight.communicate(timeout=90)
    held = r"operator alice (left the bus|silent for [0-9.]+ s): the swarm hovers, and lands in 1 s"
    assert re.search(held, err), err
    assert "the swarm lands" in err


def test_an_operator_started_again_or_not_flying_can_land_the_swarm(
    bus: tuple[Path, Config],
) -> None:
    """A restarted operator's commands were refused as late (numbers restart in each process),
    its start-up check landed the swarm, and an emergency landing by another operator was
    refused, which ended that operator's process."""
    path, cfg = bus
    with processes(["flight", "--config", str(path)]):
        alice = _operator(cfg, "alice")
        alice.open()
        alice.take_off()
        _wait(lambda: alice.step(0.02).phase is FleetPhase.HOVERING)
        checked = _operator(cfg, "carol", takeover=True)  # as `operator --takeover` checks
        checked.open()
        checked.close(land=False)
        again = _operator(cfg, "alice")  # alice's process started again: numbers from 1
        again.open()
        assert again.phase is FleetPhase.HOVERING
        again.hover()
        bob = _operator(cfg, "bob")
        bob.open()
        with pytest.raises(FlightError, match="flown by operator 'alice'"):
            bob.land()
        bob.emergency_land()  # an emergency landing is taken from anyone
        _wait(lambda: bob.step(0.02).phase is FleetPhase.LANDED, 60.0)
        for fleet in (alice, again, bob):
            fleet.close()


def test_a_second_operator_is_refused_unless_it_takes_over(bus: tuple[Path, Config]) -> None:
    path, cfg = bus
    with processes(["flight", "--config", str(path)]):
        alice, bob, carol = (
            _operator(cfg, "alice"),
            _operator(cfg, "bob"),
            _operator(cfg, "carol", True),
        )
        for fleet in (alice, bob, carol):
            fleet.open()
        alice.take_off()
        with pytest.raises(FlightError, match="the swarm is flown by operator 'alice'"):
            bob.land()
        carol.hover()
        with pytest.raises(FlightError, match="the swarm is flown by operator 'carol'"):
            alice.land()
        carol.land()
        _wait(lambda: carol.step(0.02).phase is FleetPhase.LANDED, 60.0)
        for fleet in (alice, bob, carol):
            fleet.close()


def test_late_and_malformed_commands_are_refused_not_applied(bus: tuple[Path, Config]) -> None:
    path, cfg = bus
    with processes(["flight", "--config", str(path)]):
        fleet = _operator(cfg, "alice")
        fleet.open()
        session = open_session(cfg.bus, listen=False)
        try:

            def ask(payload: bytes) -> dict[str, object]:
                for reply in session.get(command_key("default"), payload=payload, timeout=5.0):
                    if reply.ok is not None:
                        return dict(json.loads(reply.ok.payload.to_bytes()))
                raise AssertionError("no answer")

            took_off = ask(fleet_codec.encode_command("dave", 5, "take_off", {}, False))
            assert took_off["ok"] is True
            assert isinstance(took_off["applied_s"], float)  # the flight's clock when it ran
            late = ask(fleet_codec.encode_command("dave", 4, "land", {}, False))
            assert late["ok"] is False
            assert "late command land (sequence 4) from dave" in str(late["error"])
            assert "unknown fleet command" in str(ask(b'{"v": 1, "name": "explode"}')["error"])
            assert "not JSON" in str(ask(b"\xff\xfe")["error"])
            digits = b'{"v": 1, "operator": "dave", "seq": 1' + b"0" * 5000 + b', "name": "land"}'
            assert "not JSON" in str(ask(digits)["error"])  # past Python's integer digit limit
            deep = b'{"v": 1, "args": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
            assert "nested too deeply" in str(ask(deep)["error"])
            boolean = b'{"v": 1, "operator": "dave", "seq": true, "name": "land"}'
            assert "sequence number" in str(ask(boolean)["error"])
            bad = ask(fleet_codec.encode_command("dave", 6, "go_to_formation", {}, False))
            assert "go_to_formation has malformed args: KeyError('shape')" in str(bad["error"])
            _wait(lambda: fleet.state.phase in (FleetPhase.TAKING_OFF, FleetPhase.HOVERING))
        finally:
            session.close()
            fleet.close()


def test_the_bus_benchmark_times_commands_and_fans_state_out() -> None:
    import argparse

    from swarmpaint.experiments import bench_bus

    result = bench_bus.run(argparse.Namespace(commands=5, sizes="10", seconds=1.0, config=None))
    latency = result["command_latency"]
    assert latency["commands"] == 5
    assert 0 < latency["median_ms"] <= latency["p99_ms"]
    # the node's first setpoints after a command were computed after the flight ran it
    assert 0 < latency["to_node_median_ms"] <= latency["to_node_p99_ms"]
    assert "operator -> flight -> node" in bench_bus.format_text(result)
    (row,) = result["fan_out"]
    assert row["drones"] == 10
    assert row["bytes_per_message"] == 29 + 50 * 10 + 2  # header, 6 floats + 2 flags each, "[]"
    assert row["state_messages_per_s"] > 0
    assert "state fan-out" in bench_bus.format_text(result)


def test_swarmpaint_record_joins_the_bus_and_records_the_fleet(
    bus: tuple[Path, Config], tmp_path: Path, page_screen: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    from swarmpaint.app.recordings.messages import TOPIC_FLEET, TOPIC_PATH
    from swarmpaint.app.recordings.reader import read_session

    path, cfg = bus
    out = tmp_path / "bus.mcap"
    with processes(["flight", "--config", str(path)]):
        recorder = subprocess.Popen(
            [*CLI, "record", "--out", str(out), "--seconds", "10", "--config", str(path)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert recorder.stdout is not None
        assert "waiting for swarm 'default'" in recorder.stdout.readline()
        # its second line comes once the first fleet state is in the recording: only then take off
        assert "recording swarm 'default' (3 drones)" in recorder.stdout.readline()
        fleet = _operator(cfg, "alice")
        fleet.open()
        fleet.take_off()
        points = np.array([[0.0, -0.4, 1.0], [0.0, 0.4, 1.0]])
        _wait(lambda: fleet.step(0.02).phase is FleetPhase.HOVERING and fleet.is_idle)
        fleet.follow_path(TimedPath(np.array([0.0, 3.0]), points), shape="line")
        stdout, _ = recorder.communicate(timeout=60)
        fleet.close()
    assert recorder.returncode == 0
    assert f"to {out}" in stdout
    recording = read_session(out)
    states = recording.of(TOPIC_FLEET)
    assert len(states) >= 400  # 10 s of fleet time at 50 Hz, less a few dropped
    # the simulated flight is paced to real time (unpaced it stepped some 30 times faster); a
    # loaded machine may make it catch up a few late ticks
    assert len(states) <= 1.2 * 10 * cfg.swarm.control_rate_hz
    times = [s.time_s for s in states]
    assert times == sorted(times)
    # loop time from the first state, as in a session's recording (it was the flight process's
    # clock, hours on: a replay waited that long before its first state)
    assert times[0] == 0.0
    assert 9.9 <= times[-1] <= 11.0
    assert recording.logged_s[TOPIC_FLEET][0] == 0.0
    assert {s.phase for s in states} >= {FleetPhase.TAKING_OFF, FleetPhase.FOLLOWING_PATH}
    flown = [p.path for p in recording.of(TOPIC_PATH) if p.path is not None]
    np.testing.assert_allclose(flown[-1].points_m[[0, -1]], points)
    # played back state by state, every state that follows the path shows it
    play_fleet(
        recording,
        page_screen,
        ScaledClock(1000.0, SimClock()),
        publish_hz=cfg.swarm.control_rate_hz,
    )
    following = [s for s in page_screen.snapshots if s["phase"] == "following_path"]
    assert following
    assert all(s["path"]["processed_m"] for s in following)
    # the fleet alone cannot be re-run through the hand pipeline: one line, not an endless run
    from swarmpaint.app.cli import main

    assert main(["replay", str(out), "--headless", "--out", str(tmp_path / "rerun")]) == 2
    assert "holds no hand frames to re-run" in capsys.readouterr().err


def test_an_operator_session_joins_a_flying_swarm_in_hover_and_survives_a_lost_flight(
    bus: tuple[Path, Config],
) -> None:
    """A joining operator started in landed mode, where Land is "not possible"; when the flight
    process was gone, the screen showed its last state without a warning, and EMERGENCY LAND
    stalled the operator's loop for 6 s, then ended its process."""
    from swarmpaint.session.modes import Mode
    from swarmpaint.session.session import OperatorSession

    path, cfg = bus
    with processes(["flight", "--config", str(path)]) as (flight,):
        alice = _operator(cfg, "alice")
        alice.open()
        alice.take_off()
        _wait(lambda: alice.step(0.02).phase is FleetPhase.HOVERING)
        session = OperatorSession(cfg, alice)
        assert session.mode is Mode.HOVER
        assert alice.link_warning is None
        flight.kill()
        flight.wait()
        _wait(lambda: alice.link_warning is not None)
        warnings = session.snapshot()["status"]["warnings"]
        assert any(w.startswith("flight process silent for ") for w in warnings), warnings
        assert session.request("emergency_land") == []
        assert session.notice is not None
        assert session.notice.text.startswith("emergency_land refused: flight process silent for")
        assert "each node holds its drones, then lands them" in session.notice.text
        alice.close(land=False)
