"""``swarmpaint fly``: the scripted mission completes safely for 3, 10 and 50 drones."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.app.cli import main
from swarmpaint.app.mission import MISSION_PHASES, fit_zone, fly_mission, shape_path
from swarmpaint.config import Config
from swarmpaint.experiments.report import record_so_far
from swarmpaint.swarm.formations import Shape

REPORT_KEYS = {
    "drones", "duration_s", "min_separation_m", "separation_violations", "geofence_violations",
    "mean_tracking_error_m", "max_tracking_error_m", "phases_completed",
}  # fmt: skip


@pytest.mark.parametrize(("drones", "shape"), [(3, "square"), (10, "circle"), (50, "triangle")])
def test_fly_completes_every_phase_without_violations(
    drones: int, shape: str, tmp_path: Path, artifacts_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = main(
        ["fly", "--shape", shape, "--drones", str(drones), "--out", str(tmp_path), "--headless"]
    )
    assert status == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report) >= REPORT_KEYS
    assert report["drones"] == drones
    assert report["phases_completed"] == list(MISSION_PHASES)
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0
    assert report["min_separation_m"] >= 0.30
    assert 0 < report["mean_tracking_error_m"] <= report["max_tracking_error_m"] < 0.3
    assert report["duration_s"] > 10
    out = capsys.readouterr().out
    assert "phases completed: take_off, follow_path, formation, land" in out
    for name in ("top_view.png", "separation.png", "tracking_error.png"):
        png = tmp_path / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert name in out
        shutil.copy(png, artifacts_dir / f"fly_{drones}_{shape}_{name}")


@pytest.mark.slow
def test_a_thousand_drones_fly_every_phase_in_their_150_m_zone(tmp_path: Path) -> None:
    """The phases that move the swarm get the time a crossing of the grown zone takes: with a
    fixed 180 s the formation phase of 1000 drones timed out."""
    assert main(["fly", "--drones", "1000", "--out", str(tmp_path), "--headless"]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["phases_completed"] == list(MISSION_PHASES)
    assert report["zone_size_m"][0] > 100
    assert report["separation_violations"] == report["geofence_violations"] == 0
    assert report["duration_s"] > 180


def test_a_failed_flight_still_writes_its_report_naming_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With no position gain the drones never reach the formation: the phase times out, the
    error is one line, and the report of what flew says why it stopped."""
    config = tmp_path / "limp.toml"
    config.write_text("[vehicle]\nkp_per_s2 = 0\n")
    argv = ["fly", "--config", str(config), "--headless", "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "mission phase formation did not finish" in err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["phases_completed"] == ["take_off", "follow_path"]
    assert report["stopped_by"] in err
    assert (tmp_path / "out" / "top_view.png").exists()


def test_a_stopped_mission_carries_the_record_flown_so_far() -> None:
    """Ctrl-C (or a signal) ends the mission; the exception carries its record, so the report
    of the flight until then can still be written."""
    ticks = []

    def stop_after_take_off(state) -> None:
        ticks.append(state.time_s)
        if len(ticks) == 300:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as stopped:
        fly_mission(Config(), 3, "square", on_tick=stop_after_take_off)
    record = record_so_far(stopped.value)
    assert record is not None
    assert record.time_s[-1] == pytest.approx(ticks[-1])
    assert record.phases_completed == ("take_off",)


def test_fill_without_a_formation_is_refused_not_ignored(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fly", "--fill", "--out", str(tmp_path)]) == 2
    assert "--fill fills a --formation figure" in capsys.readouterr().err
    assert not (tmp_path / "report.json").exists()


def test_fly_fails_clearly_when_the_drones_cannot_fit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = main(["fly", "--shape", "circle", "--drones", "20000", "--out", str(tmp_path)])
    assert status == 2
    assert "more than 1000 m" in capsys.readouterr().err
    assert not (tmp_path / "report.json").exists()


@pytest.mark.parametrize(
    ("shape", "perimeter_m", "width_m"),
    [(Shape.SQUARE, 4.0, 1.0), (Shape.CIRCLE, math.pi, 1.0), (Shape.TRIANGLE, 3.0, 1.0)],
)
def test_shape_paths_are_closed_1m_shapes_timed_by_speed(
    shape: Shape, perimeter_m: float, width_m: float
) -> None:
    path = shape_path(shape, 1.2, 0.3)
    assert_allclose(path.points_m[0], path.points_m[-1], atol=1e-12)
    assert_allclose(path.points_m[:, 2], 1.2)
    assert np.ptp(path.points_m[:, 0]) == pytest.approx(width_m, abs=1e-3)
    steps = np.linalg.norm(np.diff(path.points_m, axis=0), axis=1)
    assert steps.sum() == pytest.approx(perimeter_m, rel=2e-3)
    assert path.duration_s == pytest.approx(steps.sum() / 0.3)
    assert steps.max() <= 0.02 + 1e-9


def test_fit_zone_grows_but_never_shrinks_the_zone() -> None:
    cfg = Config()
    assert fit_zone(cfg, 3, Shape.SQUARE).zone.size_x_m >= cfg.zone.size_x_m
    big = fit_zone(cfg, 50, Shape.CIRCLE).zone
    radius_m = cfg.swarm.spacing_m / 2 / math.sin(math.pi / 50)
    assert big.size_x_m / 2 - big.margin_m > radius_m
    assert big.size_y_m == big.size_x_m


def test_live_view_draws_the_drones_from_above() -> None:
    import matplotlib.pyplot as plt

    from swarmpaint.app.mission import LiveView
    from swarmpaint.swarm.fleet import FleetPhase, FleetState

    positions = np.array([[0.0, 0.0, 1.0], [0.5, 0.2, 1.0]])
    view = LiveView()
    for t_s, shift in ((0.0, 0.0), (0.05, 0.1), (0.2, 0.3)):
        view.update(
            FleetState(
                time_s=t_s,
                phase=FleetPhase.HOVERING,
                positions_m=positions + shift,
                velocities_mps=np.zeros((2, 3)),
                goals_m=positions,
                airborne=np.ones(2, bool),
                min_separation_m=0.54,
                path=None,
                path_progress=0.0,
            )
        )
    assert_allclose(view._artist.get_offsets(), (positions + 0.3)[:, :2])
    assert "t = 0.2 s" in view._title.get_text()
    plt.close("all")
