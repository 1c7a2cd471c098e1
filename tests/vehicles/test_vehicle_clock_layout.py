"""Clocks and the floor start grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import ConfigError
from swarmpaint.swarm.safety import outside_geofence
from swarmpaint.vehicles.clock import SimClock, WallClock
from swarmpaint.vehicles.layout import floor_grid


def test_sim_clock_jumps_forward_only() -> None:
    clock = SimClock()
    clock.wait_until(2.5)
    clock.wait_until(1.0)
    assert clock.now_s() == 2.5


def test_wall_clock_sleeps_the_remaining_time_only() -> None:
    now = [100.0]
    slept: list[float] = []

    def sleep(s: float) -> None:
        slept.append(s)
        now[0] += s

    clock = WallClock(monotonic=lambda: now[0], sleep=sleep)
    assert clock.now_s() == 0.0
    now[0] += 0.3
    clock.wait_until(0.5)
    clock.wait_until(0.4)
    assert slept == [pytest.approx(0.2)]
    assert clock.now_s() == pytest.approx(0.5)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 400), size=st.floats(2.0, 30.0), spacing=st.floats(0.3, 1.0))
def test_floor_grid_is_spaced_on_the_floor_inside_the_geofence(
    n: int, size: float, spacing: float
) -> None:
    zone = ZoneConfig(size_x_m=size, size_y_m=size * 0.7)
    columns = int((size - 0.2) / spacing + 1e-9) + 1
    rows = int((size * 0.7 - 0.2) / spacing + 1e-9) + 1
    if columns * rows < n:
        with pytest.raises(ConfigError, match="do not fit"):
            floor_grid(n, zone, spacing)
        return
    grid = floor_grid(n, zone, spacing)
    assert grid.shape == (n, 3)
    assert np.all(grid[:, 2] == 0.0)
    assert not outside_geofence(grid, zone).any()
    if n > 1:
        assert pdist(grid).min() >= spacing - 1e-9


def test_floor_grid_too_small_zone_names_the_fix() -> None:
    with pytest.raises(ConfigError, match="enlarge zone"):
        floor_grid(100, ZoneConfig(), 0.5)


def test_a_tick_pacer_waits_one_period_and_never_bursts_after_a_late_tick() -> None:
    from swarmpaint.vehicles.clock import SimClock, TickPacer

    clock = SimClock(10.0)
    pacer = TickPacer(clock)
    pacer.wait(0.02)
    assert clock.now_s() == pytest.approx(10.02)
    clock.wait_until(10.5)  # the loop was late by many ticks
    pacer.wait(0.02)
    assert clock.now_s() == pytest.approx(10.5)  # goes on from now, no catching up
    pacer.wait(0.02)
    assert clock.now_s() == pytest.approx(10.52)
    clock.wait_until(11.0)
    pacer.restart()
    pacer.wait(0.1)
    assert clock.now_s() == pytest.approx(11.1)


def test_tick_lateness_counts_only_the_ticks_a_stall_delayed() -> None:
    from swarmpaint.vehicles.clock import LATE_TICK_PERIODS, SimClock, TickPacer, tick_lateness_s

    clock = SimClock()
    pacer = TickPacer(clock)
    starts = []
    for k in range(50):
        starts.append(clock.now_s())
        if k == 10:
            clock.wait_until(clock.now_s() + 0.3)  # one tick's work stalls for 15 periods
        pacer.wait(0.02)
    late = tick_lateness_s(starts, 0.02)
    assert late[0] == 0.0
    on_time = late < LATE_TICK_PERIODS * 0.02
    assert list(np.flatnonzero(~on_time)) == [11]  # the pacer went on from the stall
    assert late[11] == pytest.approx(0.3 - 0.02)
