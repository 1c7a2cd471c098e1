"""Drawn paths stay inside the geofence with room to brake (the braking inset of process_path)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.config import Config
from swarmpaint.swarm.fleet import Fleet, FleetPhase
from swarmpaint.swarm.safety import geofence_bounds
from swarmpaint.trajectory.processing import braking_inset_m, geofence_box, process_path
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DT_S = 0.02


def _stroke_to_top_edge(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """A vertical stroke from the screen centre to its top edge (y_px = 0)."""
    t_s = np.linspace(0.0, 2.0, 40)
    x_px = np.full(t_s.size, cfg.screen.width_px / 2)
    y_px = np.linspace(cfg.screen.height_px / 2, 0.0, t_s.size)
    return t_s, np.column_stack([x_px, y_px])


@pytest.mark.parametrize("speed_mps", [0.3, 1.0])
def test_a_stroke_to_the_top_edge_is_flown_below_the_ceiling(speed_mps: float) -> None:
    cfg = Config().replace("trajectory", speed_mps=speed_mps)
    t_s, points_px = _stroke_to_top_edge(cfg)
    path = process_path(t_s, points_px, None, cfg, method="none")
    ceiling_m = geofence_bounds(cfg.zone)[1][2]
    top_m = 0.0
    with Fleet(QuadrotorSimulator(1, cfg.vehicle, cfg.zone, seed=3), cfg) as fleet:
        fleet.take_off()
        fleet.run_until_idle(DT_S, 30.0)
        fleet.follow_path(path, None)
        for _ in range(round((path.duration_s + 20.0) / DT_S)):
            state = fleet.step(DT_S)
            top_m = max(top_m, float(state.positions_m[:, 2].max()))
        assert fleet.phase is FleetPhase.HOVERING
    assert top_m < ceiling_m
    assert top_m > ceiling_m - braking_inset_m(cfg, speed_mps) - 0.05


@settings(max_examples=40, deadline=None)
@given(
    speed_mps=st.floats(0.05, 1.0),
    accel_mps2=st.floats(1.0, 5.0),
    seed=st.integers(0, 10_000),
)
def test_processed_paths_keep_the_braking_distance_from_every_wall(
    speed_mps: float, accel_mps2: float, seed: int
) -> None:
    cfg = (
        Config()
        .replace("trajectory", speed_mps=speed_mps)
        .replace("swarm", max_accel_mps2=accel_mps2)
    )
    rng = np.random.default_rng(seed)
    t_s = np.arange(30) * 0.05
    points_px = rng.uniform(0.0, 1.0, (30, 2)) * [cfg.screen.width_px, cfg.screen.height_px]
    palm_px = rng.uniform(1.0, 2.0 * cfg.screen.palm_max_px, 30)
    path = process_path(t_s, points_px, palm_px, cfg, method="none")
    inset_m = speed_mps**2 / (2.0 * accel_mps2) + cfg.swarm.goal_margin_m
    lo, hi = geofence_box(cfg.zone)
    assert braking_inset_m(cfg, speed_mps) == pytest.approx(inset_m)
    room = (hi - lo) / 2.0
    expect_lo = np.minimum(lo + inset_m, lo + room)
    expect_hi = np.maximum(hi - inset_m, hi - room)
    assert np.all(path.points_m >= expect_lo - 1e-9)
    assert np.all(path.points_m <= expect_hi + 1e-9)
