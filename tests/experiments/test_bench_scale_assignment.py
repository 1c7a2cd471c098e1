"""``bench scale``'s slot-assignment rows: ours against the optimum where it is computed."""

from __future__ import annotations

import argparse

import pytest

from swarmpaint.errors import ConfigError
from swarmpaint.experiments import bench_scale
from swarmpaint.swarm import assignment


def test_assignment_rows_give_our_total_against_the_optimum() -> None:
    args = argparse.Namespace(sizes="10", dense_max=10, assign_sizes="50,400", optimum_max=100)
    result = bench_scale.run(args)
    rows = result["assignment"]
    assert [(r["n"], r["change"]) for r in rows][:3] == [
        (50, name) for name in bench_scale.formation_changes(50)
    ]
    small, large = rows[:3], rows[3:]
    assert assignment.is_exact(50)
    assert all(r["gap"] == pytest.approx(0.0, abs=1e-9) for r in small)
    assert all(r["optimum_m2"] is None and r["gap"] is None for r in large)
    assert all(r["ours_m2"] > 0 for r in rows)
    text = bench_scale.format_text(result)
    assert "slot assignment" in text
    assert "grid -> turned grid" in text


def test_assignment_sizes_are_checked() -> None:
    args = argparse.Namespace(sizes="10", dense_max=10, assign_sizes="0", optimum_max=10)
    with pytest.raises(ConfigError, match="--sizes"):
        bench_scale.run(args)
