"""Swarm controller: crossings and head-on swaps keep the safety distance; limits and geofence hold.

The vehicles here are kinematic (each drone is exactly at its last setpoint), which is the model
the safety filter's guarantee is stated for; the quadrotor simulator is tested with the fleet.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose

from swarmpaint.config import SwarmConfig, ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.assignment import assign_slots
from swarmpaint.swarm.controller import SwarmController
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.swarm.safety import geofence_bounds, min_separation_m, outside_geofence

DT_S = 0.02
ZONE = ZoneConfig(size_x_m=6.0, size_y_m=6.0, size_z_m=3.0)
SAFE = SwarmConfig()
PAPER = dataclasses.replace(SAFE, avoidance="paper")


def fly(
    swarm: SwarmConfig,
    start: np.ndarray,
    goals: np.ndarray,
    steps: int = 1000,
    goal_speed_mps: float | None = None,
    zone: ZoneConfig = ZONE,
) -> tuple[float, np.ndarray]:
    """Kinematic flight; goals move from start to ``goals`` at ``goal_speed_mps`` (None: jump).

    Returns the smallest separation seen and the final positions.
    """
    controller = SwarmController(swarm, zone)
    pos = start.astype(float).copy()
    vel = np.zeros_like(pos)
    travel = goals - start
    length = np.linalg.norm(travel, axis=1, keepdims=True)
    closest = min_separation_m(pos)
    for k in range(steps):
        if goal_speed_mps is None:
            goal, goal_vel = goals, None
        else:
            s = np.minimum(goal_speed_mps * k * DT_S / np.maximum(length, 1e-9), 1.0)
            goal = start + s * travel
            goal_vel = np.where(s < 1.0, goal_speed_mps * travel / np.maximum(length, 1e-9), 0.0)
        out = controller.step(pos, vel, goal, DT_S, goal_velocities_mps=goal_vel)
        pos, vel = out.positions_m, out.velocities_mps
        closest = min(closest, min_separation_m(pos))
    return closest, pos


def _crossing_groups(per_group: int) -> tuple[np.ndarray, np.ndarray]:
    offsets = (np.arange(per_group) - (per_group - 1) / 2) * 0.6
    a = np.column_stack([np.full(per_group, -2.0), offsets, np.ones(per_group)])
    b = np.column_stack([offsets, np.full(per_group, -2.0), np.ones(per_group)])
    return np.vstack([a, b]), np.vstack([a + np.array([4.0, 0, 0]), b + np.array([0, 4.0, 0])])


def test_exact_head_on_swap_of_two_drones_passes_at_a_safe_distance() -> None:
    start = np.array([[-1.5, 0.0, 1.0], [1.5, 0.0, 1.0]])
    closest, final = fly(SAFE, start, start[::-1].copy(), steps=600)
    assert closest >= SAFE.safety_distance_m
    assert_allclose(final, start[::-1], atol=0.02)


def test_plain_potential_field_stalls_or_collides_in_an_exact_head_on_swap() -> None:
    start = np.array([[-1.5, 0.0, 1.0], [1.5, 0.0, 1.0]])
    closest, final = fly(PAPER, start, start[::-1].copy(), steps=600)
    swapped = np.allclose(final, start[::-1], atol=0.02)
    assert closest < SAFE.safety_distance_m or not swapped


@pytest.mark.parametrize("n", [4, 8])
def test_antipodal_swap_on_a_circle_keeps_the_safety_distance(n: int) -> None:
    start = formation_slots(Shape.CIRCLE, n, [0.0, 0.0, 1.0], 1.5)
    goals = 2 * np.array([0.0, 0.0, 1.0]) - start
    goals[:, 2] = 1.0
    closest, final = fly(SAFE, start, goals, steps=1500)
    assert closest >= SAFE.safety_distance_m
    assert_allclose(final, goals, atol=0.05)


@pytest.mark.parametrize("per_group", [3, 5])
def test_two_groups_crossing_on_timed_paths_keep_the_safety_distance(per_group: int) -> None:
    start, goals = _crossing_groups(per_group)
    closest, final = fly(SAFE, start, goals, steps=1200, goal_speed_mps=0.5)
    assert closest >= SAFE.safety_distance_m
    assert_allclose(final, goals, atol=0.05)


def test_head_on_groups_swap_sides_safely() -> None:
    start, _ = _crossing_groups(4)
    a = start[:4]
    b = a + np.array([4.0, 0.0, 0.0])
    closest, final = fly(SAFE, np.vstack([a, b]), np.vstack([b, a]), steps=1500, goal_speed_mps=0.5)
    assert closest >= SAFE.safety_distance_m
    assert_allclose(final, np.vstack([b, a]), atol=0.05)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 12))
@example(seed=10_000, n=12)
def test_random_formation_changes_never_break_the_safety_distance(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    shapes = list(Shape)
    start = formation_slots(shapes[seed % 5], n, [0.0, 0.0, 1.0], 0.6, rng.uniform(-3, 3))
    slots = formation_slots(shapes[(seed // 5) % 5], n, [*rng.uniform(-1, 1, 2), 1.2], 0.6)
    goals = slots[assign_slots(start, slots)]
    goals = goals[rng.permutation(n)] if seed % 2 else goals
    big = ZoneConfig(size_x_m=12.0, size_y_m=12.0, size_z_m=3.0)
    closest, _ = fly(SAFE, start, goals, steps=300, zone=big)
    assert closest >= SAFE.safety_distance_m


def test_a_static_obstacle_point_is_kept_at_the_safety_distance() -> None:
    start = np.array([[-1.5, 0.0, 1.0]])
    goal = np.array([[1.5, 0.0, 1.0]])
    controller = SwarmController(SAFE, ZONE)
    pos, closest = start, np.inf
    obstacle = np.array([[0.0, 0.0, 1.0]])
    for _ in range(600):
        out = controller.step(pos, np.zeros((1, 3)), goal, DT_S, obstacles_m=obstacle)
        pos = out.positions_m
        closest = min(closest, float(np.linalg.norm(pos - obstacle)))
    assert closest >= SAFE.safety_distance_m
    assert_allclose(pos, goal, atol=0.05)


def test_inactive_drones_hold_their_position_and_are_avoided() -> None:
    start = np.array([[-1.5, 0.0, 1.0], [0.0, 0.0, 1.0]])
    goals = np.array([[1.5, 0.0, 1.0], [1.0, 1.0, 1.0]])
    active = np.array([True, False])
    controller = SwarmController(SAFE, ZONE)
    pos, closest = start, np.inf
    for _ in range(600):
        out = controller.step(pos, np.zeros((2, 3)), goals, DT_S, active=active)
        assert_allclose(out.positions_m[1], start[1])
        assert_allclose(out.velocities_mps[1], 0.0)
        pos = out.positions_m
        closest = min(closest, min_separation_m(pos))
    assert closest >= SAFE.safety_distance_m
    assert_allclose(pos[0], goals[0], atol=0.05)


def test_speed_and_acceleration_limits_hold_away_from_conflicts() -> None:
    controller = SwarmController(SAFE, ZONE)
    pos = np.array([[-2.0, -2.0, 1.0], [2.0, 2.0, 1.0]])
    goals = np.array([[2.0, -2.0, 1.0], [-2.0, 2.0, 1.0]])
    previous = np.zeros((2, 3))
    for _ in range(300):
        out = controller.step(pos, previous, goals, DT_S)
        assert np.all(np.linalg.norm(out.velocities_mps, axis=1) <= SAFE.max_speed_mps + 1e-9)
        change = np.linalg.norm(out.velocities_mps - previous, axis=1)
        assert np.all(change <= SAFE.max_accel_mps2 * DT_S + 1e-9)
        assert_allclose(out.positions_m, pos + out.velocities_mps * DT_S, atol=1e-12)
        pos, previous = out.positions_m, out.velocities_mps


vectors = arrays(np.float64, (5, 3), elements=st.floats(-10.0, 10.0))


@settings(max_examples=60, deadline=None)
@given(positions=vectors, goals=vectors, goal_velocities=vectors, seed=st.integers(0, 99))
def test_no_setpoint_ever_leaves_the_geofence(
    positions: np.ndarray, goals: np.ndarray, goal_velocities: np.ndarray, seed: int
) -> None:
    controller = SwarmController(SAFE, ZONE)
    jitter = np.random.default_rng(seed)
    for _ in range(15):
        out = controller.step(positions, goal_velocities, goals, DT_S, goal_velocities)
        assert not np.any(outside_geofence(out.positions_m, ZONE))
        assert np.all(np.linalg.norm(out.velocities_mps, axis=1) <= SAFE.max_speed_mps + 1e-9)
        positions = out.positions_m + jitter.normal(0, 0.5, positions.shape)


def test_setpoints_never_lead_a_stuck_drone_by_more_than_the_leash() -> None:
    controller = SwarmController(SAFE, ZONE)
    stuck = np.array([[0.0, 0.0, 0.0]])
    for _ in range(200):
        out = controller.step(stuck, np.zeros((1, 3)), [[2.0, 2.0, 2.0]], DT_S)
    lead = np.linalg.norm(out.positions_m - stuck)
    assert lead <= SAFE.leash_m + SAFE.max_speed_mps * DT_S + 1e-9


def test_moving_goal_is_tracked_closely_with_feed_forward() -> None:
    controller = SwarmController(SAFE, ZONE)
    pos = np.array([[-2.0, 0.0, 1.0]])
    velocity = np.array([[0.3, 0.0, 0.0]])
    errors = []
    for k in range(400):
        goal = pos[:1] * 0 + [-2.0 + 0.3 * k * DT_S, 0.0, 1.0]
        out = controller.step(pos, velocity, goal, DT_S, goal_velocities_mps=velocity)
        pos = out.positions_m
        errors.append(np.linalg.norm(pos - (goal + velocity * DT_S)))
    assert max(errors[50:]) < 0.01


def test_dense_and_kdtree_neighbours_give_the_same_setpoints() -> None:
    rng = np.random.default_rng(5)
    start = formation_slots(Shape.GRID, 25, [0.0, 0.0, 1.0], 0.4)
    goals = start[rng.permutation(25)]
    for swarm in (SAFE, PAPER):
        sparse, dense = (
            SwarmController(swarm, ZONE),
            SwarmController(swarm, ZONE, neighbours="dense"),
        )
        pa = pb = start
        for _ in range(20):
            a = sparse.step(pa, pa * 0, goals, DT_S)
            b = dense.step(pb, pb * 0, goals, DT_S)
            assert_allclose(a.velocities_mps, b.velocities_mps, atol=1e-9)
            pa, pb = a.positions_m, b.positions_m


def test_geofence_bounds_are_respected_even_for_goals_outside() -> None:
    controller = SwarmController(SAFE, ZONE)
    _, hi = geofence_bounds(ZONE)
    pos = np.array([[2.5, 2.5, 2.5]])
    for _ in range(300):
        pos = controller.step(pos, np.zeros((1, 3)), [[50.0, 50.0, 50.0]], DT_S).positions_m
    assert np.all(pos[0] <= hi)
    assert_allclose(pos[0], hi, atol=0.01)


def test_bad_inputs_are_rejected_with_a_clear_message() -> None:
    controller = SwarmController(SAFE, ZONE)
    with pytest.raises(InputDataError, match=r"goals_m must have shape \(2, 3\)"):
        controller.step(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 3)), DT_S)
    with pytest.raises(InputDataError, match="NaN"):
        controller.step(np.full((2, 3), np.nan), np.zeros((2, 3)), np.zeros((2, 3)), DT_S)
    with pytest.raises(InputDataError, match="dt_s"):
        controller.step(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), 0.0)
