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


def test_assignment_sizes_are_checked_under_their_own_flag() -> None:
    args = argparse.Namespace(sizes="10", dense_max=10, assign_sizes="0", optimum_max=10)
    with pytest.raises(ConfigError, match="--assign-sizes = 0"):
        bench_scale.run(args)


def test_the_dense_sizes_are_bounded_before_any_matrix_is_made(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """--optimum-max 300000 asked numpy for a 671 GiB cost matrix."""
    from swarmpaint.app.cli import main

    for flag in ("--optimum-max", "--dense-max"):
        with pytest.raises(SystemExit) as info:
            main(["bench", "scale", "--sizes", "10", flag, "300000"])
        assert info.value.code == 2
        assert "allowed range is [1, 8000]" in capsys.readouterr().err


def test_show_rows_time_the_planning_of_a_show_that_keeps_its_distance() -> None:
    args = argparse.Namespace(sizes="10", dense_max=10, show_sizes="60,300")
    result = bench_scale.run(args)
    rows = result["show"]
    assert [r["n"] for r in rows] == [60, 300]
    assert all(r["plan_s"] > 0 and r["check_s"] >= 0 for r in rows)
    # the bundled show keeps every pair at least the safety distance plus margin apart
    assert all(r["clearance_m"] == pytest.approx(r["needed_m"]) for r in rows)
    text = bench_scale.format_text(result)
    assert "light show ring-star-heart" in text
    assert f"{300:6d}" in text


def test_above_the_exact_limit_the_turned_grid_is_untangled_to_clear_lines() -> None:
    args = argparse.Namespace(sizes="10", dense_max=10, assign_sizes="1100", optimum_max=10)
    result = bench_scale.run(args)
    (row,) = [r for r in result["assignment"] if "untangle_s" in r]
    assert row["change"] == bench_scale.LINES_CHANGE
    assert row["closest_m"] < bench_scale.DISTANCE_M  # the blocks' lines meet ...
    assert row["untangled_closest_m"] == pytest.approx(bench_scale.DISTANCE_M)  # ... untangled not
    assert "blocks and untangled" in bench_scale.format_text(result)
