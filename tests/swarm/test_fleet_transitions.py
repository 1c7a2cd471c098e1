"""Synchronized straight-line formation changes (CAPT): flown on the lines, in step, kept apart;
fixed goals, logged, where CAPT's separations do not hold or the option is off."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from swarmpaint.config import Config
from swarmpaint.swarm.assignment import is_exact
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DT_S = 0.02
CFG = Config().replace("zone", size_x_m=5.0, size_y_m=5.0)
FALLBACK = "fixed goals, not synchronized straight lines"


def _hovering(n: int, cfg: Config) -> Fleet:
    fleet = Fleet(QuadrotorSimulator(n, cfg.vehicle, cfg.zone, seed=3), cfg)
    fleet.open()
    fleet.take_off()
    fleet.run_until_idle(DT_S, 60.0)
    return fleet


def _fly_change(fleet: Fleet) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], float]:
    """Starts, goals, positions of every tick and the least separation of one formation change."""
    starts = fleet.state.positions_m.copy()
    fleet.go_to_formation("circle", [0.8, 0.6, 1.5], 0.6)
    state = fleet.step(DT_S)
    track, least_m = [state.positions_m.copy()], state.min_separation_m
    while not fleet.is_idle:
        state = fleet.step(DT_S)
        track.append(state.positions_m.copy())
        least_m = min(least_m, state.min_separation_m)
        assert len(track) < 60.0 / DT_S
    return starts, state.goals_m, track, least_m


def test_a_formation_change_flies_straight_lines_in_step(caplog: pytest.LogCaptureFixture) -> None:
    fleet = _hovering(12, CFG)
    with caplog.at_level(logging.INFO):
        starts, goals, track, least_m = _fly_change(fleet)
    assert not any(FALLBACK in r.getMessage() for r in caplog.records)
    moves = goals - starts
    lengths = np.linalg.norm(moves, axis=1)
    assert lengths.max() > 1.0
    deviations, shares = [], []
    for positions in track:
        s = np.einsum("ij,ij->i", positions - starts, moves) / lengths**2
        off = positions - (starts + np.clip(s, 0, 1)[:, None] * moves)
        deviations.append(np.linalg.norm(off, axis=1).max())
        shares.append(np.ptp(s))
    assert max(deviations) < 0.1  # on its straight line ...
    assert max(shares) < 0.1  # ... and every drone the same share of the way along
    assert least_m >= CFG.swarm.safety_distance_m + CFG.swarm.safety_margin_m
    assert np.linalg.norm(track[-1] - goals, axis=1).max() < 0.1


def _moved_after(cfg: Config, seconds: float, caplog: pytest.LogCaptureFixture) -> float:
    fleet = _hovering(6, cfg)
    starts = fleet.state.positions_m.copy()
    with caplog.at_level(logging.INFO):
        fleet.go_to_formation("circle", [0.8, 0.6, 1.5], 0.6)
    for _ in range(round(seconds / DT_S)):
        state = fleet.step(DT_S)
    return float(np.linalg.norm(state.positions_m - starts, axis=1).max())


def test_starts_closer_than_capt_needs_fly_to_fixed_goals_and_say_so(
    caplog: pytest.LogCaptureFixture,
) -> None:
    synchronized = _moved_after(CFG, 0.3, caplog)
    assert not any(FALLBACK in r.getMessage() for r in caplog.records)
    close = CFG.replace("vehicle", floor_spacing_m=0.45)
    fixed = _moved_after(close, 0.3, caplog)
    assert any(
        FALLBACK in r.getMessage() and "CAPT needs 0.495 m" in r.getMessage()
        for r in caplog.records
    )
    # the minimum-jerk start is gentle; the potential field pulls at once
    assert synchronized < 0.03 < fixed


def test_the_option_turns_synchronized_lines_off(caplog: pytest.LogCaptureFixture) -> None:
    off = CFG.replace("swarm", synchronized_transitions=False)
    assert _moved_after(off, 0.3, caplog) > 0.03
    assert not any(FALLBACK in r.getMessage() for r in caplog.records)


def test_a_large_swarm_untangles_its_blocks_and_flies_straight_lines(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Above the exact limit the block assignment leaves pairs whose paths meet (0.08 m apart on
    this change, a grid to a turned, spread one); untangled, the lines are clear and flown."""
    n = 1500
    assert not is_exact(n)
    cfg = Config().replace("zone", size_x_m=50.0, size_y_m=50.0)
    fleet = _hovering(n, cfg)
    starts = fleet.state.positions_m.copy()
    with caplog.at_level(logging.INFO):
        fleet.go_to_formation("grid", [0.5, 0.0, 2.5], 0.78, rotation_rad=0.52)
    assert not any(FALLBACK in r.getMessage() for r in caplog.records)
    least_m, track = math.inf, []
    while not fleet.is_idle:
        state = fleet.step(DT_S)
        least_m = min(least_m, state.min_separation_m)
        track.append(state.positions_m.copy())
        assert len(track) < 120.0 / DT_S
    moves = state.goals_m - starts
    lengths = np.linalg.norm(moves, axis=1)
    shares = [np.ptp(np.einsum("ij,ij->i", p - starts, moves) / lengths**2) for p in track]
    assert max(shares) < 0.1  # every drone the same share of its straight line
    assert least_m >= cfg.swarm.safety_distance_m + cfg.swarm.safety_margin_m
