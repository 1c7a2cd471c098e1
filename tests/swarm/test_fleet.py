"""Fleet API: phase rules, take-off, path following, formations, landing and emergency landing."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.distance import pdist

from swarmpaint.config import Config
from swarmpaint.errors import FlightError, InputDataError
from swarmpaint.swarm.fleet import Fleet, FleetPhase, _spread_layout, _waiting_above
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleState
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DT_S = 0.02
CFG = Config().replace("zone", size_x_m=4.0, size_y_m=4.0)


class KeepLastState:
    """A backend wrapper that remembers the state and motor mask seen last (even after close)."""

    def __init__(self, inner: QuadrotorSimulator) -> None:
        self.inner = inner
        self.last: VehicleState | None = None
        self.active: BoolArray | None = None
        self.closed = False

    @property
    def n_drones(self) -> int:
        return self.inner.n_drones

    @property
    def is_simulated(self) -> bool:
        return self.inner.is_simulated

    def open(self) -> None:
        self.inner.open()

    def problems(self) -> list[str]:
        return self.inner.problems()

    def close(self) -> None:
        self.last = self.inner.state()
        self.closed = True
        self.inner.close()

    def state(self) -> VehicleState:
        self.last = self.inner.state()
        return self.last

    def send_setpoints(self, p: FloatArray, v: FloatArray, active: BoolArray) -> None:
        self.active = active.copy()
        self.inner.send_setpoints(p, v, active)

    def advance(self, dt_s: float) -> None:
        self.inner.advance(dt_s)

    def stop_motors(self) -> None:
        self.inner.stop_motors()


def _fleet(n: int = 4, cfg: Config = CFG, start: np.ndarray | None = None) -> Fleet:
    fleet = Fleet(QuadrotorSimulator(n, cfg.vehicle, cfg.zone, start_positions_m=start), cfg)
    fleet.open()
    return fleet


def _run(fleet: Fleet, done: Callable[[], bool], timeout_s: float = 30.0) -> list[float]:
    separations = []
    for _ in range(round(timeout_s / DT_S)):
        if done():
            return separations
        separations.append(fleet.step(DT_S).min_separation_m)
    raise AssertionError(f"not done after {timeout_s} s; phase {fleet.phase}")


def _hovering(n: int = 4) -> Fleet:
    fleet = _fleet(n)
    fleet.take_off()
    _run(fleet, lambda: fleet.is_idle)
    return fleet


def _square_path(height_m: float = 1.0) -> TimedPath:
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]])
    points = np.column_stack([corners, np.full(5, height_m)])
    return TimedPath(np.arange(5) * 1.0 / CFG.trajectory.speed_mps, points)


def test_take_off_lifts_every_drone_to_the_height_and_hovers() -> None:
    fleet = _fleet(4)
    start = fleet.state.positions_m.copy()
    fleet.take_off(1.2)
    assert fleet.phase is FleetPhase.TAKING_OFF
    assert not fleet.is_idle
    seps = _run(fleet, lambda: fleet.is_idle)
    state = fleet.state
    assert state.phase is FleetPhase.HOVERING
    assert state.airborne.all()
    assert_allclose(state.positions_m[:, 2], 1.2, atol=0.1)
    assert_allclose(state.positions_m[:, :2], start[:, :2], atol=0.05)
    assert min(seps) >= CFG.swarm.safety_distance_m


def test_landed_fleet_allows_only_take_off() -> None:
    fleet = _fleet(3)
    for command in (
        fleet.hover,
        lambda: fleet.follow_path(_square_path()),
        lambda: fleet.go_to_formation(Shape.LINE, [0, 0, 1]),
        lambda: fleet.set_formation_pose([0, 0, 1]),
    ):
        with pytest.raises(FlightError, match="while landed"):
            command()
    fleet.land()
    assert fleet.phase is FleetPhase.LANDED
    fleet.take_off()
    with pytest.raises(FlightError, match="cannot take off while taking_off"):
        fleet.take_off()


def test_formation_pose_needs_formation_phase_and_bad_height_is_refused() -> None:
    fleet = _hovering(3)
    with pytest.raises(FlightError, match="set the formation pose while hovering"):
        fleet.set_formation_pose([0, 0, 1])
    with pytest.raises(FlightError, match="step needs a positive"):
        fleet.step(0.0)
    landed = _fleet(2)
    with pytest.raises(FlightError, match="take-off height"):
        landed.take_off(50.0)


def test_go_to_formation_reaches_the_slots_with_least_travel_assignment() -> None:
    fleet = _hovering(4)
    center = np.array([0.3, -0.2, 1.3])
    fleet.go_to_formation(Shape.SQUARE, center, 0.7, 0.4)
    seps = _run(fleet, lambda: fleet.is_idle)
    slots = formation_slots(Shape.SQUARE, 4, center, 0.7, 0.4)
    goals = fleet.state.goals_m
    assert_allclose(np.sort(goals, axis=0), np.sort(slots, axis=0), atol=1e-9)
    assert_allclose(fleet.state.positions_m, goals, atol=GOAL_TOL)
    assert min(seps) >= CFG.swarm.safety_distance_m


GOAL_TOL = 0.1


def test_set_formation_pose_moves_slots_without_reassignment() -> None:
    fleet = _hovering(3)
    fleet.go_to_formation(Shape.LINE, [0, 0, 1], 0.6, 0.0)
    _run(fleet, lambda: fleet.is_idle)
    before = fleet.state.goals_m
    index = np.argsort(before[:, 0])
    fleet.set_formation_pose([0.2, 0.1, 1.2], 0.8, math.pi / 2)
    goals = fleet.step(DT_S).goals_m
    assert_allclose(goals.mean(axis=0), [0.2, 0.1, 1.2], atol=1e-9)
    assert_allclose(np.diff(goals[index, 1]), 0.8, atol=1e-9)
    assert_allclose(goals[:, 0], 0.2, atol=1e-9)
    fleet.set_formation_pose([0, 0, 1], 0.01)
    spacing = pdist(fleet.step(DT_S).goals_m).min()
    assert spacing >= CFG.swarm.safety_distance_m


def test_a_formation_pose_with_a_nan_centre_is_refused_and_the_goals_kept() -> None:
    fleet = _hovering(3)
    fleet.go_to_formation(Shape.LINE, [0, 0, 1], 0.6, 0.0)
    before = fleet.step(DT_S).goals_m
    for centre in ([math.nan, 0, 1], [0, math.inf, 1]):
        with pytest.raises(InputDataError, match="formation centre must be 3 finite numbers"):
            fleet.set_formation_pose(centre)
    assert np.all(np.isfinite(fleet.step(DT_S).goals_m))
    assert_allclose(fleet.state.goals_m, before)


def test_formation_is_kept_inside_the_geofence_or_refused() -> None:
    fleet = _hovering(3)
    fleet.go_to_formation(Shape.LINE, [5.0, 0, 1], 0.6)
    goals = fleet.step(DT_S).goals_m
    wall_m = CFG.zone.size_x_m / 2 - CFG.zone.margin_m
    assert goals[:, 0].max() == pytest.approx(wall_m - CFG.swarm.goal_margin_m)
    with pytest.raises(FlightError, match="smaller spacing"):
        fleet.go_to_formation(Shape.LINE, [0, 0, 1], 3.0)


def test_follow_path_flies_the_centre_along_the_path_then_hovers() -> None:
    fleet = _hovering(3)
    path = _square_path()
    fleet.follow_path(path, Shape.LINE, 0.6)
    centres, expected = [], []
    seen_approach = False
    while fleet.phase is FleetPhase.FOLLOWING_PATH:
        state = fleet.step(DT_S)
        seen_approach |= state.approaching
        if not state.approaching and state.path is not None:
            centres.append(state.positions_m.mean(axis=0))
            expected.append(state.goals_m.mean(axis=0))
        assert state.time_s < 60
    assert seen_approach
    centres_m, expected_m = np.array(centres), np.array(expected)
    assert np.linalg.norm(centres_m - expected_m, axis=1).mean() < 0.05
    assert_allclose(expected_m.min(axis=0)[:2], [-0.5, -0.5], atol=0.02)
    assert_allclose(expected_m.max(axis=0)[:2], [0.5, 0.5], atol=0.02)
    assert fleet.phase is FleetPhase.HOVERING
    assert fleet.state.path is None


def test_land_brakes_descends_and_stops_motors() -> None:
    backend = KeepLastState(QuadrotorSimulator(4, CFG.vehicle, CFG.zone))
    fleet = Fleet(backend, CFG)
    fleet.open()
    fleet.take_off()
    _run(fleet, lambda: fleet.is_idle)
    xy = fleet.state.positions_m[:, :2].copy()
    fleet.land()
    fleet.land()
    assert fleet.phase is FleetPhase.LANDING
    _run(fleet, lambda: fleet.phase is FleetPhase.LANDED)
    state = fleet.state
    assert not state.airborne.any()
    assert_allclose(state.positions_m[:, 2], 0.0)
    assert_allclose(state.positions_m[:, :2], xy, atol=0.05)
    fleet.step(DT_S)
    assert backend.active is not None
    assert not backend.active.any()


def _to_phase(phase: FleetPhase) -> Fleet:
    fleet = _fleet(4)
    if phase is FleetPhase.LANDED:
        return fleet
    fleet.take_off()
    if phase is FleetPhase.TAKING_OFF:
        for _ in range(30):
            fleet.step(DT_S)
        return fleet
    _run(fleet, lambda: fleet.is_idle)
    if phase is FleetPhase.FOLLOWING_PATH:
        fleet.follow_path(_square_path(1.5), Shape.GRID)
        _run(fleet, lambda: not fleet.state.approaching)
        for _ in range(40):
            fleet.step(DT_S)
    elif phase is FleetPhase.FORMATION:
        fleet.go_to_formation(Shape.CIRCLE, [0.5, 0.5, 1.4], 0.6)
        for _ in range(20):
            fleet.step(DT_S)
    elif phase is FleetPhase.LANDING:
        fleet.land()
        for _ in range(60):
            fleet.step(DT_S)
    assert fleet.phase is phase
    return fleet


@pytest.mark.parametrize("phase", [p for p in FleetPhase if p is not FleetPhase.EMERGENCY])
def test_emergency_land_from_every_phase_lands_every_drone(phase: FleetPhase) -> None:
    fleet = _to_phase(phase)
    fleet.emergency_land()
    if phase is not FleetPhase.LANDED:
        assert fleet.phase is FleetPhase.EMERGENCY
        for command in (fleet.take_off, fleet.hover, fleet.land):
            with pytest.raises(FlightError, match="emergency landing in progress"):
                command()
    seps = _run(fleet, lambda: fleet.phase is FleetPhase.LANDED, timeout_s=10.0)
    assert not fleet.state.airborne.any()
    assert_allclose(fleet.state.positions_m[:, 2], 0.0)
    assert min(seps, default=np.inf) >= CFG.swarm.safety_distance_m


def test_emergency_descends_faster_than_a_normal_landing() -> None:
    times = {}
    for name in ("land", "emergency_land"):
        fleet = _to_phase(FleetPhase.HOVERING)
        start_s = fleet.state.time_s
        getattr(fleet, name)()
        _run(fleet, lambda fleet=fleet: fleet.phase is FleetPhase.LANDED)
        times[name] = fleet.state.time_s - start_s
    assert times["emergency_land"] < 0.75 * times["land"]


def test_a_drone_above_another_waits_until_the_lower_one_is_down() -> None:
    positions = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 0.4], [2.0, 0.0, 1.0], [2.1, 0.0, 0.0]])
    flying = np.array([True, True, True, False])
    assert _waiting_above(positions, flying, 0.45).tolist() == [True, False, False, False]


def test_context_manager_lands_every_drone_on_exception() -> None:
    backend = KeepLastState(QuadrotorSimulator(3, CFG.vehicle, CFG.zone))
    fleet = Fleet(backend, CFG)

    def fly_then_fail() -> None:
        with fleet:
            fleet.take_off()
            _run(fleet, lambda: fleet.is_idle)
            fleet.go_to_formation(Shape.TRIANGLE, [0, 0, 1.2], 0.6)
            for _ in range(10):
                fleet.step(DT_S)
            raise RuntimeError("operator code failed")

    with pytest.raises(RuntimeError, match="operator code failed"):
        fly_then_fail()
    assert backend.closed
    assert backend.last is not None
    assert not backend.last.airborne.any()
    assert fleet.phase is FleetPhase.LANDED


def test_close_pairs_on_the_floor_climb_together_and_hover_r0_apart() -> None:
    start = np.array([[0.0, 0.0, 0.0], [0.35, 0.0, 0.0], [1.5, 1.5, 0.0]])
    fleet = Fleet(QuadrotorSimulator(3, CFG.vehicle, CFG.zone, start_positions_m=start), CFG)
    fleet.open()
    fleet.take_off()
    for _ in range(round(0.8 / DT_S)):
        state = fleet.step(DT_S)
    assert state.airborne.all()
    seps = _run(fleet, lambda: fleet.is_idle, timeout_s=60)
    assert fleet.state.airborne.all()
    assert pdist(fleet.state.goals_m).min() >= CFG.swarm.r0_m - 1e-9
    assert min(seps) >= CFG.swarm.safety_distance_m


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 60), gap=st.floats(0.1, 1.0))
def test_take_off_layout_is_the_floor_layout_spread_to_r0(seed: int, n: int, gap: float) -> None:
    xy = np.random.default_rng(seed).uniform(-1.5, 1.5, (n, 2))
    xy[1] = xy[0] + [gap, 0.0]
    positions = np.column_stack([xy, np.zeros(n)])
    r0 = 0.45
    offsets = _spread_layout(positions, r0)
    assert_allclose(offsets.mean(axis=0), 0.0, atol=1e-9)
    assert_allclose(offsets[:, 2], 0.0)
    nearest = pdist(xy).min()
    assert pdist(offsets).min() == pytest.approx(max(nearest, r0))
    scale = max(1.0, r0 / nearest)
    assert_allclose(offsets[:, :2], (xy - xy.mean(axis=0)) * scale, atol=1e-9)
