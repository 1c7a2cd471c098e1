"""The mission recorder keeps exact running figures and a plot trace of fixed size, however long
the mission: a live session may run for hours."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.config import ZoneConfig
from swarmpaint.experiments.report import MissionRecorder, Running, summarize, trace_capacity
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.swarm.safety import min_separation_m

ZONE = ZoneConfig()
PHASES = list(FleetPhase)


def _state(k: int, rng: np.random.Generator, n: int = 3) -> FleetState:
    p = rng.uniform([-1.2, -1.2, 0.0], [1.2, 1.2, 2.1], size=(n, 3))
    phase = PHASES[(k // 37) % len(PHASES)]
    return FleetState(
        time_s=0.02 * k, phase=phase, positions_m=p, velocities_mps=np.zeros_like(p),
        goals_m=p + rng.normal(0.0, 0.05, size=p.shape), airborne=p[:, 2] > 0.05,
        min_separation_m=min_separation_m(p), path=None, path_progress=0.0,
    )  # fmt: skip


def test_trace_is_capped_by_count_and_spans_the_whole_mission() -> None:
    rng = np.random.default_rng(1)
    rec = MissionRecorder(0.3, ZONE, trace_ticks=64)
    states = [_state(k, rng) for k in range(1000)]
    sizes = []
    for s in states:
        rec.record(s)
        sizes.append(rec.retained_ticks)
    assert max(sizes) == 64
    record = rec.finish()
    assert record.stride == 16  # 1000 ticks in at most 64 samples: every 16th
    # every 16th tick, then the last tick (999) appended by finish
    expected = [states[k].time_s for k in range(0, 1000, 16)] + [states[-1].time_s]
    np.testing.assert_allclose(record.time_s, expected)
    np.testing.assert_array_equal(record.positions_m[-1], states[-1].positions_m)
    np.testing.assert_array_equal(record.positions_m[5], states[80].positions_m)
    assert record.phase[5] == states[80].phase.value


def test_running_figures_are_exact_over_every_tick_not_only_the_sampled_ones() -> None:
    rng = np.random.default_rng(2)
    rec = MissionRecorder(0.3, ZONE, trace_ticks=64)
    states = [_state(k, rng) for k in range(700)]
    for s in states:
        rec.record(s)
    report = summarize(rec.finish())
    follow = [s for s in states if s.phase is FleetPhase.FOLLOWING_PATH]
    errors = np.concatenate([np.linalg.norm(s.positions_m - s.goals_m, axis=1) for s in follow])
    assert report["mean_tracking_error_m"] == pytest.approx(errors.mean(), abs=1e-4)
    assert report["max_tracking_error_m"] == pytest.approx(errors.max(), abs=1e-4)
    assert report["rms_tracking_error_m"] == pytest.approx(np.sqrt(np.mean(errors**2)), abs=1e-4)
    seps = [s.min_separation_m for s in states]
    assert report["min_separation_m"] == pytest.approx(min(seps), abs=1e-4)
    assert report["duration_s"] == pytest.approx(states[-1].time_s)
    close = sum(int(np.sum(_pair_distances(s.positions_m) < 0.3)) for s in states)
    assert report["separation_violations"] == close


def _pair_distances(p: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    return d[np.triu_indices(len(p), 1)]


def test_capacity_shrinks_with_the_swarm_size_but_never_below_a_floor() -> None:
    assert trace_capacity(3) == 4096
    assert trace_capacity(100) == 4000
    assert trace_capacity(10_000) == 64
    assert trace_capacity(1_000_000) == 64


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.floats(-1e6, 1e6), min_size=0, max_size=5), max_size=20))
def test_running_statistics_match_numpy(chunks: list[list[float]]) -> None:
    r = Running()
    for chunk in chunks:
        r.add(chunk)
    values = np.array([v for c in chunks for v in c])
    assert r.count == values.size
    if values.size:
        assert r.mean == pytest.approx(values.mean(), rel=1e-9, abs=1e-6)
        assert r.low == values.min()
        assert r.high == values.max()
        assert r.rms == pytest.approx(np.sqrt(np.mean(values**2)), rel=1e-9, abs=1e-6)
    else:
        assert np.isnan(r.mean)
        assert np.isnan(r.rms)
        assert np.isnan(r.span)
