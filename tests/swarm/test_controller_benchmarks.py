"""The crossing and scale benchmarks run and report figures that show the controller's behaviour."""

from __future__ import annotations

import argparse

import pytest

from swarmpaint.errors import ConfigError
from swarmpaint.experiments import bench_crossing, bench_scale


def test_crossing_benchmark_keeps_the_safety_distance_with_our_controller() -> None:
    args = argparse.Namespace(drones_per_group=2, speed=0.5, vehicles="kinematic")
    result = bench_crossing.run(args)
    runs = {(r["scenario"], r["method"]): r for r in result["runs"]}
    assert set(runs) == {(s, m) for s in ("cross", "head_on") for m in ("paper", "safe")}
    for scenario in ("cross", "head_on"):
        ours = runs[(scenario, "safe")]
        assert ours["min_separation_m"] >= result["safety_distance_m"]
        assert ours["separation_violation_ticks"] == 0
        assert ours["time_to_complete_s"] is not None
    assert runs[("head_on", "paper")]["time_to_complete_s"] is None
    assert "min sep" in bench_crossing.format_text(result)


def test_scale_benchmark_times_each_size_and_compares_neighbour_searches() -> None:
    result = bench_scale.run(argparse.Namespace(sizes="10,100", dense_max=100))
    assert [r["n"] for r in result["closed_loop"]] == [10, 100]
    for row in result["closed_loop"]:
        assert row["total_ms"] > 0
        assert row["real_time_factor"] == pytest.approx(20.0 / row["total_ms"], rel=0.01)
    assert result["growth_10x"][0]["from_n"] == 10
    assert all(r["dense_ms"] is not None for r in result["paper_field"])
    assert "real time" in bench_scale.format_text(result)


def test_scale_benchmark_splits_the_largest_tick_into_controller_and_simulator() -> None:
    result = bench_scale.run(argparse.Namespace(sizes="100,10", dense_max=0))
    split = result["time_split"]
    big = result["closed_loop"][0]
    assert split["n"] == 100
    assert split["controller_share"] == pytest.approx(
        big["controller_ms"] / (big["controller_ms"] + big["simulator_ms"]), abs=1e-3
    )
    assert split["controller_share"] + split["simulator_share"] == pytest.approx(1.0)
    assert "where the time goes at n = 100" in bench_scale.format_text(result)
    loops = {r["n"]: r for r in result["full_loop"]}
    assert sorted(loops) == [10, 100]
    for row in loops.values():
        assert row["total_ms"] == pytest.approx(
            row["fleet_step_ms"] + row["recording_ms"], abs=2e-3
        )
        assert row["tick_share"] == pytest.approx(row["total_ms"] / 20.0, abs=1e-3)
        assert row["cpu_ms"] > 0
    assert "full loop: fleet step" in bench_scale.format_text(result)


@pytest.mark.parametrize(
    ("text", "named"), [("abc", "'abc' is not a number"), ("10,0", "--sizes = 0"), (",", "empty")]
)
def test_scale_benchmark_refuses_bad_sizes_with_one_line(text: str, named: str) -> None:
    with pytest.raises(ConfigError, match=named) as caught:
        bench_scale.run(argparse.Namespace(sizes=text, dense_max=100))
    assert "\n" not in str(caught.value)
