"""The headless demo: the bundled synthetic-hand recording through the real pipeline."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from swarmpaint.app.cli import main
from swarmpaint.experiments.make_demo_recording import (
    DEMO_COMMANDS,
    bundled_demo_path,
    write_demo,
)
from swarmpaint.perception.recording import read_meta, read_recording


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path]:
    out = tmp_path_factory.mktemp("demo")
    status = main(["demo", "--headless", "--out", str(out)])
    return status, json.loads((out / "report.json").read_text()), out


def test_every_phase_completes_in_the_scripted_order(demo):
    status, report, _ = demo
    assert status == 0
    assert report["command_names"] == list(DEMO_COMMANDS)
    assert report["commands_total"] == len(DEMO_COMMANDS)  # all of them: fewer than 256 kept
    assert report["phases_completed"] == [
        "take_off",
        "draw",
        "fly_path",
        "formation",
        "hand_control",
        "land",
    ]
    sources = {c["name"]: c["source"] for c in report["commands"]}
    assert set(sources.values()) == {"gesture"}
    times = [c["t_s"] for c in report["commands"]]
    assert times == sorted(times)


def test_no_safety_violation_and_the_square_is_tracked(demo):
    _, report, _ = demo
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0
    assert report["min_separation_m"] >= report["safety_distance_m"]
    assert report["mean_tracking_error_m"] < 0.05
    assert report["max_tracking_error_m"] < 0.15
    motion = report["formation_motion"]
    assert motion["center_travel_m"] >= 0.2
    assert motion["rotation_range_rad"] >= 0.2
    assert motion["spacing_range_m"] >= 0.1


def test_plots_are_written(demo, artifacts_dir):
    _, report, out = demo
    assert report["plots"] == ["top_view.png", "separation.png", "tracking_error.png"]
    for name in report["plots"]:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        (artifacts_dir / f"demo_{name}").write_bytes(data)


def test_bundled_recording_says_synthetic_and_stores_no_labels():
    path = bundled_demo_path()
    assert path.stat().st_size < 200_000
    meta = read_meta(path)
    assert meta["source"] == "synthetic"
    assert "synthetic" in meta["made_with"]
    with gzip.open(path, "rt", encoding="utf-8") as f:
        lines = f.read().splitlines()[1:]
    assert all("label" not in line and "gesture" not in line for line in lines)


def test_bundled_recording_follows_the_script(tmp_path):
    """Same segments, frame times and hand presence as the script (landmark values may differ
    once the synthetic hand model changes: re-make it with ``swarmpaint demo --record-script``)."""
    fresh = tmp_path / "demo.jsonl.gz"
    write_demo(fresh)
    meta_a, frames_a = read_recording(fresh)
    meta_b, frames_b = read_recording(bundled_demo_path())
    assert meta_a["segments"] == meta_b["segments"]
    assert [f.timestamp_s for f in frames_a] == [f.timestamp_s for f in frames_b]
    assert [len(f.hands) for f in frames_a] == [len(f.hands) for f in frames_b]
