"""The bus with real processes: `swarmpaint node` subprocesses on 127.0.0.1 and the flight in this one.

A swarm served by two nodes flies the scripted mission as in one process; a node killed in
formation leaves its drones as obstacles and the others hover; a flight process that goes away
leaves each node hovering, then landing; nodes that do not cover the swarm are named; a node
keeps its drones inside its geofence whatever setpoints it is sent.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from swarmpaint.app.cli import main
from swarmpaint.bus.backend import BusBackend
from swarmpaint.config import Config
from swarmpaint.errors import DeviceError
from swarmpaint.swarm.fleet import Fleet, FleetPhase

pytestmark = pytest.mark.slow

DT_S = 0.02


@pytest.fixture
def config_file(tmp_path: Path, endpoint: str) -> tuple[Path, Config]:
    text = (
        "[zone]\nsize_x_m = 4.0\nsize_y_m = 4.0\n[swarm]\nn_drones = 6\n"
        f'[bus]\nendpoint = "{endpoint}"\nland_after_s = 2.0\n'
    )
    path = tmp_path / "bus.toml"
    path.write_text(text, encoding="utf-8")
    cfg = Config().replace("zone", size_x_m=4.0, size_y_m=4.0).replace("swarm", n_drones=6)
    return path, cfg.replace("bus", endpoint=endpoint, land_after_s=2.0).replace(
        "vehicle", backend="bus"
    )


@contextmanager
def nodes(
    config: Path, *slices: tuple[str, int, int]
) -> Iterator[dict[str, subprocess.Popen[str]]]:
    """`swarmpaint node` processes, one per (name, offset, count)."""
    children = {}
    for name, offset, count in slices:
        argv = [sys.executable, "-m", "swarmpaint.app.cli", "node", "--name", name]
        argv += ["--offset", str(offset), "--drones", str(count), "--config", str(config)]
        children[name] = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    try:
        yield children
    finally:
        for child in children.values():
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
        for child in children.values():
            try:
                child.wait(timeout=60)
            except subprocess.TimeoutExpired:
                child.kill()


def _step_until(fleet: Fleet, done: Callable[[], bool], timeout_s: float = 60.0) -> float:
    least = np.inf
    for _ in range(round(timeout_s / DT_S)):
        if done():
            return least
        least = min(least, fleet.step(DT_S).min_separation_m)
    raise AssertionError(f"not done within {timeout_s} s; phase {fleet.phase}")


def test_two_nodes_fly_the_mission_as_one_swarm(
    config_file: tuple[Path, Config], tmp_path: Path
) -> None:
    path, _cfg = config_file
    out = tmp_path / "fly"
    with nodes(path, ("a", 0, 3), ("b", 3, 3)) as children:
        status = main(
            ["fly", "--backend", "bus", "--config", str(path), "--out", str(out), "--headless"]
        )
        children["a"].send_signal(signal.SIGTERM)
        assert children["a"].wait(timeout=60) == 130
        stderr = children["a"].stderr
        assert stderr is not None
        assert "geofence" not in stderr.read()  # the flight's own setpoints need no clamping
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert status == 0
    assert report["drones"] == 6
    assert report["phases_completed"] == ["take_off", "follow_path", "formation", "land"]
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0
    assert report["drones_withdrawn"] == 0


def test_a_node_killed_in_formation_leaves_obstacles_and_the_others_hover(
    config_file: tuple[Path, Config],
) -> None:
    path, cfg = config_file
    cfg = cfg.replace("swarm", on_drone_lost="hover")
    with nodes(path, ("a", 0, 3), ("b", 3, 3)) as children:
        backend = BusBackend(cfg)
        with Fleet(backend, cfg) as fleet:
            fleet.take_off()
            least = _step_until(fleet, lambda: fleet.is_idle)
            fleet.go_to_formation("line", [0.0, 0.0, 1.0], spacing_m=0.6, rotation_rad=0.4)
            least = min(least, _step_until(fleet, lambda: fleet.is_idle))
            os.kill(children["b"].pid, signal.SIGKILL)
            least = min(least, _step_until(fleet, lambda: fleet.state.withdrawn is not None))
            assert fleet.phase is FleetPhase.HOVERING
            assert fleet.state.withdrawn is not None
            assert fleet.state.withdrawn.tolist() == [False] * 3 + [True] * 3
            least = min(least, _step_until(fleet, lambda: fleet.is_idle))
            assert fleet.state.airborne[:3].all()
            fleet.land()
            least = min(least, _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDED))
    assert least >= cfg.swarm.safety_distance_m


def test_a_node_whose_flight_process_goes_away_hovers_then_lands(
    config_file: tuple[Path, Config],
) -> None:
    path, cfg = config_file
    with nodes(path, ("a", 0, 6)) as children:
        backend = BusBackend(cfg)
        fleet = Fleet(backend, cfg)
        fleet.open()
        fleet.take_off()
        _step_until(fleet, lambda: fleet.is_idle)
        assert fleet.state.airborne.all()
        backend.close()  # the flight process vanishes: no landing, no goodbye
        stderr = children["a"].stderr
        assert stderr is not None
        lines = []
        for line in iter(stderr.readline, ""):  # the node says what it does, in order
            lines.append(line.strip())
            if "every drone landed" in line:
                break
    said = [line.split(": ", 2)[-1] for line in lines if "swarmpaint.bus.node" in line]
    assert said[0].startswith("no setpoints for")
    assert said[0].endswith("hovering")
    assert said[1] == "no setpoints: landing"
    assert said[2] == "every drone landed"


def test_a_node_that_joins_a_formed_swarm_is_ignored_and_takes_no_drone_down(
    config_file: tuple[Path, Config],
) -> None:
    """A second node started for drones 0-2 (a typo in --offset) while node a flies them."""
    path, cfg = config_file
    with nodes(path, ("a", 0, 3), ("b", 3, 3)):
        backend = BusBackend(cfg)
        with Fleet(backend, cfg) as fleet:
            fleet.take_off()
            _step_until(fleet, lambda: fleet.is_idle)
            with nodes(path, ("late", 0, 3)):
                _step_until(fleet, lambda: "late" in backend.refused)
                for _ in range(round(1.0 / DT_S)):  # a second more: nothing is lost
                    state = fleet.step(DT_S)
                    assert state.withdrawn is None
                    assert state.airborne.all()
            assert set(backend.nodes) == {"a", "b"}
            fleet.land()
            _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDED)


def test_a_second_process_of_a_flying_nodes_name_cuts_both_off_and_the_rest_fly_on(
    config_file: tuple[Path, Config],
) -> None:
    """Two radios would fly two sets of drones into the same slots: neither gets setpoints."""
    path, cfg = config_file
    cfg = cfg.replace("swarm", on_drone_lost="hover")
    with nodes(path, ("a", 0, 3), ("b", 3, 3)):
        backend = BusBackend(cfg)
        with Fleet(backend, cfg) as fleet:
            fleet.take_off()
            _step_until(fleet, lambda: fleet.is_idle)
            with nodes(path, ("a", 0, 3)):
                _step_until(fleet, lambda: fleet.state.withdrawn is not None)
                assert backend.nodes["a"] == (0, 3, False)
                assert fleet.state.withdrawn is not None
                assert fleet.state.withdrawn.tolist() == [True] * 3 + [False] * 3
                _step_until(fleet, lambda: fleet.is_idle)
                assert fleet.state.airborne[3:].all()
            fleet.land()
            _step_until(fleet, lambda: fleet.phase is FleetPhase.LANDED)


def test_nodes_that_do_not_cover_the_swarm_are_named(config_file: tuple[Path, Config]) -> None:
    path, cfg = config_file
    cfg = cfg.replace("bus", discover_timeout_s=3.0)
    with (
        nodes(path, ("a", 0, 3)),
        pytest.raises(DeviceError, match=r"no node serves drone\(s\) 3-5"),
    ):
        Fleet(BusBackend(cfg), cfg).open()


def test_a_node_keeps_its_drones_in_its_geofence_whatever_setpoints_a_peer_writes(
    config_file: tuple[Path, Config],
) -> None:
    """Without access control any peer can write a node's setpoints; one that sent drones to
    50 m flew them through the walls, as the node applied whatever the bus said. Drone 1's
    setpoint is inside the zone, but its velocity (2 m/s up) alone would carry it 0.3 m past
    the ceiling."""
    import queue

    from swarmpaint.bus import messages
    from swarmpaint.bus.zenoh_session import open_session, setpoints_key, state_key
    from swarmpaint.swarm.safety import geofence_bounds

    path, cfg = config_file
    fence_lo_m, fence_hi_m = geofence_bounds(cfg.zone)
    target_m = np.array([[50.0, -50.0, 30.0], [-50.0, 50.0, 1.0]])
    states: queue.Queue[messages.State] = queue.Queue()
    with nodes(path, ("a", 0, 2)) as children:
        session = open_session(cfg.bus, listen=True)
        try:
            session.declare_subscriber(
                state_key(cfg.bus.swarm, "a"),
                lambda sample: states.put(messages.decode_state(sample.payload.to_bytes())),
            )
            forged = session.declare_publisher(setpoints_key(cfg.bus.swarm, "a"))
            seen_m = []
            for seq in range(1, 601):  # 12 s of node ticks, one forged message for each
                velocity_mps = np.sign(target_m) * 2.0
                msg = messages.Setpoints(seq, 0.0, 0, target_m, velocity_mps, np.ones(2, bool))
                forged.put(messages.encode_setpoints(msg))
                seen_m.append(states.get(timeout=30).positions_m)
        finally:
            session.close()
        children["a"].send_signal(signal.SIGTERM)
        _, stderr = children["a"].communicate(timeout=60)
    seen = np.array(seen_m)
    overshoot_m = 0.05  # of the drone's own dynamics; the fence is zone.margin_m (0.1 m) inside
    assert (seen >= fence_lo_m - overshoot_m).all()
    assert (seen <= fence_hi_m + overshoot_m).all()
    corner_m = np.clip(target_m[0], fence_lo_m, fence_hi_m)
    np.testing.assert_allclose(seen[-1, 0], corner_m, atol=0.05)  # held on the fence
    clamped = [line for line in stderr.splitlines() if "would leave the geofence" in line]
    assert clamped, stderr
    assert len(clamped) <= 4  # one line per 5 s, with a count
