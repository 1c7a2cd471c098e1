"""Safe flight whatever the configuration: goals inside the fence, dense take-off, landing in gusts,
paths for any swarm the zone holds, and the paper's plain field kept to simulation."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, FlightError
from swarmpaint.swarm.fleet import Fleet, FleetPhase, landing_spots_m
from swarmpaint.swarm.formations import Figure
from swarmpaint.swarm.safety import geofence_bounds, outside_geofence
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleState
from swarmpaint.vehicles.layout import floor_grid
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DT_S = 0.02


def _fly(fleet: Fleet, done: object, timeout_s: float) -> list[float]:
    """Step until ``done()``; the minimum separation of every tick."""
    assert callable(done)
    separations = []
    for _ in range(round(timeout_s / DT_S)):
        if done():
            return separations
        separations.append(fleet.step(DT_S).min_separation_m)
    raise AssertionError(f"not done after {timeout_s} s; phase {fleet.phase}")


def _hovering(n: int, cfg: Config, seed: int = 0) -> Fleet:
    fleet = Fleet(QuadrotorSimulator(n, cfg.vehicle, cfg.zone, seed=seed), cfg)
    fleet.open()
    fleet.take_off()
    _fly(fleet, lambda: fleet.is_idle, 60.0)
    return fleet


def test_a_formation_pushed_against_the_walls_hovers_inside_the_fence() -> None:
    cfg = Config()
    fleet = _hovering(4, cfg, seed=5)
    fleet.go_to_formation("square", [5.0, 5.0, 5.0], 0.6)
    hi = geofence_bounds(cfg.zone)[1]
    margin_m = cfg.swarm.goal_margin_m
    goals = fleet.state.goals_m
    assert np.all(goals[:, :2] <= hi[:2] - margin_m + 1e-9)
    assert np.all(goals[:, 2] <= hi[2] - margin_m + 1e-9)
    outside = 0
    for _ in range(round(10.0 / DT_S)):
        state = fleet.step(DT_S)
        outside += int(outside_geofence(state.positions_m, cfg.zone, 1e-6).sum())
    assert outside == 0


def test_hover_under_the_ceiling_is_held_inside_the_margin() -> None:
    cfg = Config()
    fleet = _hovering(1, cfg)
    fleet.go_to_formation("line", [0.0, 0.0, 10.0])
    _fly(fleet, lambda: fleet.is_idle, 20.0)
    fleet.hover()
    ceiling_m = geofence_bounds(cfg.zone)[1][2]
    goal_z = fleet.step(DT_S).goals_m[0, 2]
    assert goal_z <= ceiling_m - cfg.swarm.goal_margin_m + 1e-9


@pytest.mark.parametrize("height_m", [1.9, 1.87])
def test_a_take_off_height_outside_the_inset_zone_is_refused(height_m: float) -> None:
    with pytest.raises(ConfigError, match=r"swarm\.takeoff_height_m"):
        Config().replace("swarm", takeoff_height_m=height_m)
    fleet = Fleet(QuadrotorSimulator(1, Config().vehicle, Config().zone), Config())
    fleet.open()
    with pytest.raises(FlightError, match="take-off height"):
        fleet.take_off(height_m)


def test_a_layout_closer_than_the_safety_distance_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"vehicle\.floor_spacing_m"):
        Config().replace("vehicle", floor_spacing_m=0.15)
    cfg = Config()
    grid = floor_grid(16, cfg.zone, 0.15)
    fleet = Fleet(QuadrotorSimulator(16, cfg.vehicle, cfg.zone, start_positions_m=grid), cfg)
    with pytest.raises(
        ConfigError, match=r"0\.150 m apart.*swarm\.safety_distance_m = 0\.3.*0\.35"
    ):
        fleet.open()
    start = np.array([[0.0, 0.0, 0.0], [0.34, 0.0, 0.0]])
    fleet = Fleet(QuadrotorSimulator(2, cfg.vehicle, cfg.zone, start_positions_m=start), cfg)
    with pytest.raises(ConfigError, match="closer than"):
        fleet.open()


def test_the_floor_grid_advice_does_not_suggest_a_denser_grid() -> None:
    with pytest.raises(ConfigError) as caught:
        floor_grid(100, Config().zone, 0.5)
    message = str(caught.value)
    assert "lower vehicle.floor_spacing_m" not in message
    assert "swarm.safety_distance_m" in message


def test_a_dense_swarm_of_100_takes_off_in_parallel() -> None:
    cfg = (
        Config()
        .replace("zone", size_x_m=5.0, size_y_m=5.0)
        .replace("vehicle", floor_spacing_m=0.35)
    )
    fleet = Fleet(QuadrotorSimulator(100, cfg.vehicle, cfg.zone, seed=2), cfg)
    fleet.open()
    start = fleet.state.positions_m.copy()
    assert np.isclose(np.min(np.ptp(start[:, :2], axis=0)), 9 * 0.35)
    fleet.take_off()
    seps = _fly(fleet, lambda: fleet.is_idle, 40.0)
    state = fleet.state
    assert state.phase is FleetPhase.HOVERING
    assert state.airborne.all()
    np.testing.assert_allclose(state.positions_m[:, 2], cfg.swarm.takeoff_height_m, atol=0.1)
    assert min(seps) >= cfg.swarm.safety_distance_m


class _Radio:
    """A backend that is not a simulation (as a radio link to real drones is), flying the simulator."""

    is_simulated = False

    def __init__(self, inner: QuadrotorSimulator) -> None:
        self.inner = inner

    @property
    def n_drones(self) -> int:
        return self.inner.n_drones

    def open(self) -> None:
        self.inner.open()

    def problems(self) -> list[str]:
        return self.inner.problems()

    def close(self) -> None:
        self.inner.close()

    def state(self) -> VehicleState:
        return self.inner.state()

    def send_setpoints(self, p: FloatArray, v: FloatArray, active: BoolArray) -> None:
        self.inner.send_setpoints(p, v, active)

    def advance(self, dt_s: float) -> None:
        self.inner.advance(dt_s)

    def stop_motors(self) -> None:
        self.inner.stop_motors()


def test_landing_of_100_drones_finishes_in_strong_gusts() -> None:
    cfg = (
        Config()
        .replace("zone", size_x_m=5.0, size_y_m=5.0)
        .replace("vehicle", disturbance_mps2=3.0)
    )
    fleet = _hovering(100, cfg, seed=7)
    fleet.land()
    seps = _fly(fleet, lambda: fleet.phase is FleetPhase.LANDED, 40.0)
    assert not fleet.state.airborne.any()
    assert min(seps) >= cfg.swarm.safety_distance_m


@pytest.mark.parametrize("n", [5, 9, 16])
def test_a_path_is_flown_by_any_swarm_the_default_zone_holds(n: int) -> None:
    cfg = Config()
    fleet = _hovering(n, cfg)
    corners = np.array([[-0.8, 0.0, 0.5], [0.8, 0.0, 0.5], [0.8, 0.0, 1.9], [-0.8, 0.0, 1.9]])
    points = np.concatenate([corners, corners[:1]])
    t_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]) / 0.3
    fleet.follow_path(TimedPath(t_s, points), "line", 0.6)
    outside = 0
    seps = []
    for _ in range(round(120.0 / DT_S)):
        if fleet.phase is FleetPhase.HOVERING:
            break
        state = fleet.step(DT_S)
        seps.append(state.min_separation_m)
        outside += int(outside_geofence(state.positions_m, cfg.zone, 1e-6).sum())
    assert fleet.phase is FleetPhase.HOVERING
    assert outside == 0
    assert min(seps) >= cfg.swarm.safety_distance_m


def test_the_papers_plain_field_warns_in_simulation_and_is_refused_on_real_drones(
    caplog: pytest.LogCaptureFixture,
) -> None:
    cfg = Config().replace("swarm", avoidance="paper")
    with caplog.at_level(logging.WARNING):
        Fleet(QuadrotorSimulator(2, cfg.vehicle, cfg.zone), cfg).open()
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("0.001 m" in message and "turns by pi" in message for message in warned)
    radio = _Radio(QuadrotorSimulator(2, cfg.vehicle, cfg.zone))
    with pytest.raises(ConfigError, match=r"swarm\.avoidance = 'paper'.*simulator"):
        Fleet(radio, cfg).open()
    safe = Config()
    fleet = Fleet(_Radio(QuadrotorSimulator(2, safe.vehicle, safe.zone)), safe)
    fleet.open()
    assert fleet.phase is FleetPhase.LANDED


def _turn_square_by_pi(avoidance: str) -> float:
    """Smallest separation [m] while a 16-drone square turns by pi, each drone keeping its slot."""
    cfg = Config().replace("zone", size_x_m=4.0, size_y_m=4.0).replace("swarm", avoidance=avoidance)
    fleet = _hovering(16, cfg, seed=1)
    fleet.go_to_formation("square", [0.0, 0.0, 1.0], 0.6)
    _fly(fleet, lambda: fleet.is_idle, 60.0)
    fleet.set_formation_pose([0.0, 0.0, 1.0], 0.6, math.pi)
    return min(_fly(fleet, lambda: fleet.is_idle, 60.0))


def test_the_risk_the_paper_field_warning_names_is_measured() -> None:
    assert _turn_square_by_pi("paper") < 0.01
    assert _turn_square_by_pi("safe") >= Config().swarm.safety_distance_m


def test_a_take_off_layout_that_cannot_spread_inside_the_zone_is_refused() -> None:
    cfg = Config().replace("vehicle", floor_spacing_m=0.35)
    fleet = Fleet(QuadrotorSimulator(25, cfg.vehicle, cfg.zone), cfg)
    fleet.open()
    with pytest.raises(FlightError, match=r"take-off layout of 25 drones spread to swarm\.r0_m"):
        fleet.take_off()
    assert fleet.phase is FleetPhase.LANDED


def test_a_path_no_formation_can_fly_inside_the_zone_is_refused() -> None:
    cfg = Config()
    fleet = _hovering(16, cfg)
    points = np.array([[-0.5, 0.0, 1.0], [0.5, 0.0, 1.0]])
    with pytest.raises(FlightError, match=r"a line formation of 16 drones on a path at 1\.00 m/s"):
        fleet.follow_path(TimedPath(np.array([0.0, 1.0]), points), "line", 0.6)
    assert fleet.phase is FleetPhase.HOVERING


@pytest.mark.parametrize("emergency", [False, True])
def test_drones_stacked_one_above_another_land_side_by_side(emergency: bool) -> None:
    """A layered formation (an upright figure, a 3D show): the upper drone waited for the lower
    one to land, then landed on top of it (0.05 m apart); now it moves aside as it waits."""
    cfg = Config()
    fleet = _hovering(3, cfg)
    stacked = [[0.0, 0.0, 1.0], [0.0, 0.0, 1.6], [0.8, 0.0, 1.0]]  # drone 1 over drone 0
    figure, spacing_m = Figure.from_slots(stacked)
    fleet.go_to_formation(figure, [0.0, 0.0, 1.3], spacing_m)
    _fly(fleet, lambda: fleet.is_idle, 60.0)
    assert _closest_xy_m(fleet.state.positions_m) < 0.1  # one above the other
    fleet.emergency_land() if emergency else fleet.land()
    seps = _fly(fleet, lambda: fleet.phase is FleetPhase.LANDED, 60.0)
    assert min(seps) >= cfg.swarm.safety_distance_m
    apart_m = cfg.swarm.safety_distance_m + cfg.swarm.safety_margin_m
    assert _closest_xy_m(fleet.state.positions_m) >= apart_m - 0.05


def _closest_xy_m(positions_m: FloatArray) -> float:
    """The smallest horizontal distance between two drones."""
    xy = positions_m[:, :2]
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    return float(np.min(gaps + np.eye(len(xy)) * 1e9))


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 40), layers=st.integers(1, 3))
def test_landing_spots_keep_apart_and_move_only_higher_drones(
    seed: int, n: int, layers: int
) -> None:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-2.0, 2.0, (n, 2))
    xy[n // 2 :] = xy[: n - n // 2] + rng.normal(0.0, 0.05, (n - n // 2, 2))  # pairs on top
    height = rng.integers(0, layers + 1, n).astype(float) + rng.uniform(0.0, 0.01, n)
    height[rng.random(n) < 0.2] = -np.inf  # down already, or out of control: never moved
    lo, hi = np.array([-5.0, -5.0]), np.array([5.0, 5.0])
    spots = landing_spots_m(xy, height, 0.35, lo, hi)
    fixed = ~np.isfinite(height)
    np.testing.assert_array_equal(spots[fixed], xy[fixed])
    moved = np.any(spots != xy, axis=1)
    for k in np.flatnonzero(moved):  # only a drone that had a lower one too close moves
        lower = (height < height[k]) | ((height == height[k]) & (np.arange(n) != k))
        assert (np.linalg.norm(xy[lower] - xy[k], axis=1) < 0.35).any()
    gaps = np.linalg.norm(spots[:, None] - spots[None], axis=2) + np.eye(n) * 9
    movable = ~fixed[:, None] | ~fixed[None, :]  # two fixed drones may be close: they stay put
    assert (gaps[movable] >= 0.35 - 1e-9).all()
    assert np.all((spots >= lo) & (spots <= hi))
