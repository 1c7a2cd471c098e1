"""Mission report figures from hand-made fleet states: violations, tracking error, plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.experiments.plots import write_plots
from swarmpaint.experiments.report import MissionRecorder, summarize, write_report
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.swarm.safety import min_separation_m
from swarmpaint.trajectory.types import TimedPath

ZONE = ZoneConfig()
PATH = TimedPath(np.array([0.0, 1.0]), np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]]))


def _state(t_s: float, positions: list[list[float]], goals: list[list[float]], phase: FleetPhase,
           approaching: bool = False) -> FleetState:  # fmt: skip
    p = np.array(positions, dtype=float)
    return FleetState(
        time_s=t_s, phase=phase, positions_m=p, velocities_mps=np.zeros_like(p),
        goals_m=np.array(goals, dtype=float), airborne=p[:, 2] > 0,
        min_separation_m=min_separation_m(p),
        path=PATH if phase is FleetPhase.FOLLOWING_PATH else None,
        path_progress=0.0, approaching=approaching,
    )  # fmt: skip


def test_summary_counts_violations_and_tracking_error_only_while_tracking(tmp_path: Path) -> None:
    rec = MissionRecorder(0.30, ZONE)
    follow = FleetPhase.FOLLOWING_PATH
    rec.record(_state(0.0, [[0, 0, 0], [0.5, 0, 0]], [[0, 0, 0], [0.5, 0, 0]], FleetPhase.LANDED))
    rec.record(_state(0.1, [[0, 0, 1], [0.2, 0, 1]], [[1, 0, 1], [0.2, 0, 1]], follow, True))
    rec.record(_state(0.2, [[0, 0, 1], [0.6, 0, 1]], [[0.1, 0, 1], [0.6, 0, 1.3]], follow))
    rec.record(_state(0.3, [[5, 0, 1], [0.6, 0, 1]], [[5, 0, 1], [0.6, 0, 1]], FleetPhase.HOVERING))
    rec.completed("follow_path")
    record = rec.finish()
    report = summarize(record, shape="square")
    assert report["separation_violations"] == 1
    assert report["geofence_violations"] == 1
    assert report["min_separation_m"] == pytest.approx(0.2)
    assert report["mean_tracking_error_m"] == pytest.approx(0.2)
    assert report["max_tracking_error_m"] == pytest.approx(0.3)
    assert report["duration_s"] == pytest.approx(0.3)
    assert report["phases_completed"] == ["follow_path"]
    assert report["shape"] == "square"
    assert len(record.paths_m) == 1
    write_report(tmp_path / "r" / "report.json", report)
    assert (tmp_path / "r" / "report.json").is_file()
    files = write_plots(record, tmp_path / "plots", r0_m=0.45)
    assert [f.name for f in files] == ["top_view.png", "separation.png", "tracking_error.png"]
    assert all(f.stat().st_size > 10_000 for f in files)


def test_empty_recorder_says_what_to_do() -> None:
    with pytest.raises(InputDataError, match="record"):
        MissionRecorder(0.3, ZONE).finish()


@pytest.mark.filterwarnings("error")  # matplotlib warned of identical low and high xlims
def test_a_run_stopped_in_its_first_tick_plots_without_warnings(tmp_path: Path) -> None:
    rec = MissionRecorder(0.30, ZONE)
    rec.record(_state(0.0, [[0, 0, 0], [0.5, 0, 0]], [[0, 0, 0], [0.5, 0, 0]], FleetPhase.LANDED))
    files = write_plots(rec.finish(), tmp_path)
    assert [f.name for f in files] == ["top_view.png", "separation.png", "tracking_error.png"]


def test_every_legend_of_the_top_view_lies_inside_the_figure() -> None:
    """The legend under the axes was cut off at the figure's bottom edge."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from swarmpaint.experiments.plots import plot_top_view

    rec = MissionRecorder(0.30, ZONE)
    follow = FleetPhase.FOLLOWING_PATH
    rec.record(_state(0.0, [[0, 0, 0], [0.5, 0, 0]], [[0, 0, 0], [0.5, 0, 0]], FleetPhase.LANDED))
    rec.record(_state(0.1, [[0, 0, 1], [0.5, 0, 1]], [[0, 0, 1], [0.5, 0, 1]], follow))
    rec.record(
        _state(0.2, [[0, 0, 1], [0.5, 0, 1]], [[0, 0, 1], [0.5, 0, 1]], FleetPhase.FORMATION)
    )
    fig = plot_top_view(rec.finish())
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    page = fig.get_window_extent(renderer)
    assert [legend.get_texts()[0].get_text() for legend in fig.legends] == [
        "commanded (each drone's slot)"
    ]
    for legend in fig.legends:
        box = legend.get_window_extent(renderer)
        assert page.x0 <= box.x0 < box.x1 <= page.x1, f"{box} outside {page}"
        assert page.y0 <= box.y0 < box.y1 <= page.y1, f"{box} outside {page}"
