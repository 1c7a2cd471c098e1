"""Quadrotor simulator physics (paper III.E): hover thrust, tilt limit, step response, the floor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from swarmpaint.config import Config, VehicleConfig, ZoneConfig
from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.vehicles.backend import VehicleBackend
from swarmpaint.vehicles.clock import SimClock
from swarmpaint.vehicles.simulator import GRAVITY_MPS2, QuadrotorSimulator

CALM = VehicleConfig(disturbance_mps2=0.0)
ZONE = ZoneConfig()
DT_S = 0.02


def _sim(start: np.ndarray, vehicle: VehicleConfig = CALM) -> QuadrotorSimulator:
    sim = QuadrotorSimulator(len(start), vehicle, ZONE, start_positions_m=start)
    sim.open()
    return sim


def _fly(sim: QuadrotorSimulator, target: np.ndarray, seconds: float) -> list[np.ndarray]:
    sim.send_setpoints(target, np.zeros_like(target), np.ones(len(target), dtype=bool))
    tilts = []
    for _ in range(round(seconds / DT_S)):
        sim.advance(DT_S)
        tilts.append(sim.tilt_rad)
    return tilts


def test_simulator_is_a_vehicle_backend() -> None:
    assert isinstance(QuadrotorSimulator(2, CALM, ZONE), VehicleBackend)


def test_hover_thrust_equals_weight_and_position_holds() -> None:
    start = np.array([[0.0, 0.0, 1.0], [0.5, 0.5, 1.5]])
    sim = _sim(start)
    _fly(sim, start, 3.0)
    weight_n = CALM.mass_kg * GRAVITY_MPS2
    assert_allclose(sim.thrust_n, weight_n, rtol=1e-6)
    assert_allclose(sim.state().positions_m, start, atol=1e-6)
    assert np.all(sim.state().airborne)


def test_tilt_never_exceeds_limit_and_limit_is_reached() -> None:
    start = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    target = np.array([[20.0, 0.0, 1.0], [-15.0, 15.0, 1.5]])
    tilts = np.array(_fly(_sim(start), target, 4.0))
    limit = math.radians(CALM.max_tilt_deg)
    assert tilts.max() <= limit + 1e-12
    assert tilts.max() >= limit - math.radians(0.5)


@settings(max_examples=15, deadline=None)
@given(
    tilt_deg=st.floats(5.0, 45.0),
    seed=st.integers(0, 2**31),
)
def test_tilt_limit_holds_for_any_targets(tilt_deg: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    start = rng.uniform([-1, -1, 0.5], [1, 1, 1.5], (16, 3))
    target = start + rng.uniform(-30, 30, (16, 3)) * np.array([1, 1, 0.1])
    vehicle = VehicleConfig(max_tilt_deg=tilt_deg, disturbance_mps2=0.0)
    tilts = np.array(_fly(_sim(start, vehicle), target, 1.0))
    assert tilts.max() <= math.radians(tilt_deg) + 1e-12


def test_thrust_stays_within_thrust_to_weight() -> None:
    start = np.array([[0.0, 0.0, 0.5]])
    sim = _sim(start)
    sim.send_setpoints(np.array([[0.0, 0.0, 30.0]]), np.zeros((1, 3)), np.ones(1, bool))
    peak = 0.0
    for _ in range(50):
        sim.advance(DT_S)
        peak = max(peak, float(sim.thrust_n[0]))
    assert peak == pytest.approx(CALM.thrust_to_weight * CALM.mass_kg * GRAVITY_MPS2, rel=1e-9)


def test_step_response_settles_without_large_overshoot() -> None:
    start = np.array([[0.0, 0.0, 1.0]])
    target = np.array([[1.0, 0.0, 1.0]])
    sim = _sim(start)
    sim.send_setpoints(target, np.zeros((1, 3)), np.ones(1, bool))
    x = []
    for _ in range(round(4.0 / DT_S)):
        sim.advance(DT_S)
        x.append(sim.state().positions_m[0, 0])
    assert max(x) - 1.0 < 0.05
    assert abs(x[round(2.0 / DT_S)] - 1.0) < 0.05
    state = sim.state()
    assert_allclose(state.positions_m, target, atol=0.01)
    assert np.linalg.norm(state.velocities_mps) < 0.02


def test_drone_on_floor_stays_until_thrust_exceeds_weight() -> None:
    start = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    sim = _sim(start)
    below_floor = np.array([[0.3, 0.2, -0.5], [1.0, 0.0, 1.0]])
    sim.send_setpoints(below_floor, np.zeros((2, 3)), np.ones(2, bool))
    for _ in range(50):
        sim.advance(DT_S)
        state = sim.state()
        assert_allclose(state.positions_m[0], [0.0, 0.0, 0.0], atol=0)
    assert sim.thrust_n[0] < CALM.mass_kg * GRAVITY_MPS2
    assert not state.airborne[0]
    assert state.airborne[1]
    assert state.positions_m[1, 2] > 0.5


def test_falling_drone_stops_on_the_floor_never_below() -> None:
    start = np.array([[0.0, 0.0, 1.0]])
    sim = _sim(start)
    sim.send_setpoints(start, np.zeros((1, 3)), np.ones(1, bool))
    sim.advance(0.5)
    sim.stop_motors()
    heights = []
    for _ in range(100):
        sim.advance(DT_S)
        heights.append(sim.state().positions_m[0, 2])
    assert min(heights) == 0.0
    assert heights[-1] == 0.0
    assert not sim.state().airborne[0]
    assert_allclose(sim.state().velocities_mps, 0.0)
    assert sim.thrust_n[0] == 0.0


def test_drones_are_independent_in_the_vectorized_model() -> None:
    rng = np.random.default_rng(3)
    start = rng.uniform([-1, -1, 0.5], [1, 1, 1.5], (5, 3))
    target = rng.uniform([-1, -1, 0.5], [1, 1, 1.5], (5, 3))
    together = _sim(start)
    _fly(together, target, 1.0)
    for i in range(5):
        alone = _sim(start[i : i + 1])
        _fly(alone, target[i : i + 1], 1.0)
        assert_allclose(alone.state().positions_m[0], together.state().positions_m[i], atol=1e-12)


def test_advance_takes_whole_physics_steps_and_moves_the_clock() -> None:
    clock = SimClock()
    sim = QuadrotorSimulator(1, CALM, ZONE, clock=clock)
    sim.open()
    for _ in range(7):
        sim.advance(0.02)
    assert sim.time_s == pytest.approx(0.14, abs=1e-12)
    assert clock.now_s() == pytest.approx(0.14, abs=1e-12)
    assert sim.state().time_s == pytest.approx(0.14, abs=1e-12)


def test_default_start_is_the_floor_grid() -> None:
    cfg = Config()
    sim = QuadrotorSimulator(4, cfg.vehicle, cfg.zone)
    sim.open()
    state = sim.state()
    assert_allclose(state.positions_m[:, 2], 0.0)
    assert not state.airborne.any()
    assert_allclose(np.ptp(state.positions_m[:, 0]), cfg.vehicle.floor_spacing_m)


def test_bad_calls_raise_clear_errors() -> None:
    sim = QuadrotorSimulator(2, CALM, ZONE)
    with pytest.raises(DeviceError, match="not open"):
        sim.state()
    sim.open()
    with pytest.raises(InputDataError, match="positions"):
        sim.send_setpoints(np.zeros((3, 3)), np.zeros((2, 3)), np.ones(2, bool))
    with pytest.raises(InputDataError, match="finite"):
        sim.send_setpoints(np.full((2, 3), np.nan), np.zeros((2, 3)), np.ones(2, bool))
    with pytest.raises(InputDataError, match="dt_s"):
        sim.advance(-1.0)
    with pytest.raises(InputDataError, match="below the floor"):
        QuadrotorSimulator(1, CALM, ZONE, start_positions_m=[[0, 0, -1.0]]).open()
