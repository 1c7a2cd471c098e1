"""``bench safety``: random missions fly without violations; an unsafe configuration is caught."""

from __future__ import annotations

import argparse

import pytest

from swarmpaint.experiments import bench_safety
from swarmpaint.experiments.bench_safety import Mission, Step, fly_mission, mission_config
from swarmpaint.swarm.formations import Shape

pytestmark = pytest.mark.slow


def test_the_ci_run_of_50_missions_keeps_the_safety_distance_and_finishes() -> None:
    """The benchmark's default run (50 missions of 3 to 1 000 drones), as the issue asks CI to."""
    result = bench_safety.run(
        argparse.Namespace(missions=50, seed=0, max_drones=1000, avoidance="safe")
    )
    assert result["violations"] == 0
    assert result["unfinished"] == []
    assert result["min_separation_m"] >= result["safety_distance_m"]
    assert len(result["runs"]) == 50
    assert result["drones"][1] > 100  # large missions too, not only small ones
    assert {kind for run in result["runs"] for kind in run["steps"]} >= {"formation"}
    assert "violations: 0 ticks" in bench_safety.format_text(result)


def test_missions_are_drawn_from_the_seed_within_the_sizes() -> None:
    first = bench_safety.make_missions(60, seed=9, max_drones=300)
    assert first == bench_safety.make_missions(60, seed=9, max_drones=300)
    assert first != bench_safety.make_missions(60, seed=10, max_drones=300)
    sizes = [m.n for m in first]
    assert min(sizes) >= 3
    assert max(sizes) <= 300
    assert sum(n > 200 for n in sizes) == 1
    assert sum(n <= 16 for n in sizes) >= 50


def test_the_paper_field_turning_a_square_by_pi_is_reported_as_violating() -> None:
    turn = Step("crossing", Shape.SQUARE, (0.0, 0.0, 0.33), 0.6, 0.0)
    mission = Mission(0, 16, (Step("formation", Shape.SQUARE, (0.0, 0.0, 0.33), 0.6, 0.0), turn))
    unsafe = fly_mission(mission, mission_config(mission, avoidance="paper"))
    assert unsafe["violating_ticks"] > 0
    assert unsafe["min_separation_m"] < 0.3
    safe = fly_mission(mission, mission_config(mission))
    assert safe["violating_ticks"] == 0
    assert safe["failure"] is None
    text = bench_safety.format_text(
        {
            "missions": 1,
            "avoidance": "paper",
            "safety_distance_m": 0.3,
            "drones": [16, 16],
            "min_separation_m": unsafe["min_separation_m"],
            "violations": unsafe["violating_ticks"],
            "violating_missions": [0],
            "unfinished": [],
            "runs": [unsafe],
        }
    )
    assert "mission 0 (16 drones, formation+crossing)" in text
