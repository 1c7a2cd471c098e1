"""``swarmpaint show check``, ``fly --show`` and ``fly --formation`` from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarmpaint.app.cli import main
from swarmpaint.app.show_runs import SHOW_PHASES

FAST_SHOW = """
name = "too fast"
height_m = 2.0
spacing_m = 0.6

[[keyframe]]
name = "here"
time_s = 0.0
shape = "grid"

[[keyframe]]
name = "dash"
time_s = 1.0
shape = "grid"
center_m = [5.0, 0.0, 0.0]
"""

SMALL_SHOW = """
name = "small"
height_m = 1.5
spacing_m = 0.6
zone_m = [6.0, 6.0, 3.0]

[[keyframe]]
name = "circle"
time_s = 0.0
hold_s = 0.5
shape = "circle"

[[keyframe]]
name = "line"
time_s = 6.0
hold_s = 0.5
shape = "line"
rotation_deg = 45.0
"""


def test_show_check_passes_the_bundled_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", "check", "ring-star-heart", "--drones", "100"]) == 0
    out = capsys.readouterr().out
    assert "OK: every keyframe passes" in out
    for name in ("ring", "star", "heart"):
        assert f"({name})" in out


@pytest.mark.slow
def test_show_check_passes_the_bundled_show_for_2000_drones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["show", "check", "ring-star-heart", "--drones", "2000"]) == 0
    assert "OK: every keyframe passes" in capsys.readouterr().out


def test_show_check_refuses_an_impossible_speed_naming_the_keyframe(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    show = tmp_path / "fast.toml"
    show.write_text(FAST_SHOW)
    assert main(["show", "check", str(show), "--drones", "9"]) == 1
    out = capsys.readouterr().out
    assert "REFUSED keyframe 2 (dash): the transition needs 9.38 m/s" in out
    assert "keyframe 1 (here)" not in "".join(ln for ln in out.splitlines() if "REFUSED" in ln)


def test_a_malformed_show_file_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    show = tmp_path / "bad.toml"
    show.write_text('name = "x"\n[[keyframe]]\ntime_s = 0\nshape = "blob"\n')
    assert main(["show", "check", str(show)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "unknown shape 'blob'" in err


def test_fly_show_flies_every_keyframe_without_violations(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    show = tmp_path / "small.toml"
    show.write_text(SMALL_SHOW)
    out = tmp_path / "out"
    assert main(["fly", "--show", str(show), "--drones", "6", "--out", str(out), "--headless"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["phases_completed"] == list(SHOW_PHASES)
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0
    assert report["min_separation_m"] >= 0.35


def test_fly_refuses_a_show_that_fails_its_check_before_take_off(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    show = tmp_path / "fast.toml"
    show.write_text(FAST_SHOW)
    out = tmp_path / "out"
    assert main(["fly", "--show", str(show), "--drones", "9", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "refused before flight" in err
    assert "keyframe 2 (dash)" in err
    assert not (out / "report.json").exists()


def test_fly_formation_from_a_csv_puts_each_drone_on_a_slot(tmp_path: Path) -> None:
    slots = tmp_path / "slots.csv"
    slots.write_text("x_m,y_m,z_m\n-0.5,0,1\n0.5,0,1\n0,0.6,1.3\n")
    out = tmp_path / "out"
    assert main(["fly", "--formation", str(slots), "--drones", "3", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["phases_completed"] == list(SHOW_PHASES)
    assert report["separation_violations"] == 0


def test_fly_formation_from_an_image_fills_its_figure(tmp_path: Path) -> None:
    """A logo as a PNG (a black ring on white): the drones fill the ring and fly it safely."""
    import cv2
    import numpy as np

    image = np.full((300, 300), 255, np.uint8)
    cv2.circle(image, (150, 150), 120, 0, -1)
    cv2.circle(image, (150, 150), 50, 255, -1)
    logo = tmp_path / "logo.png"
    cv2.imwrite(str(logo), image)
    out = tmp_path / "out"
    args = ["fly", "--formation", str(logo), "--fill", "--drones", "12", "--out", str(out)]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["phases_completed"] == list(SHOW_PHASES)
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0


def _uses(levels: int) -> str:
    """An SVG of ``levels`` groups, each of ten uses of the one below: 10^(levels-1) squares in
    a file of 250 bytes a level."""
    xlink = "http://www.w3.org/1999/xlink"
    body = ['<defs><rect id="l0" width="5" height="5"/>']
    for i in range(1, levels):
        uses = "".join(f'<use xlink:href="#l{i - 1}" x="{j}"/>' for j in range(10))
        body.append(f'<g id="l{i}">{uses}</g>')
    body.append(f'</defs><use xlink:href="#l{levels - 1}"/>')
    return f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="{xlink}">{"".join(body)}</svg>'


USE_FAN_OUT = _uses(7)
USE_ITSELF = '<svg xmlns="http://www.w3.org/2000/svg"><g id="a"><use href="#a"/><rect width="5" height="5"/></g></svg>'


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("slots.csv", "x_m,y_m,z_m\n1,2\n", "slot 1: 2 columns"),
        ("slots.csv", "x_m,y_m,z_m\n1,2,nan\n", "slot 1: 'nan' is not a number"),
        (
            "slots.csv",
            "0,0,1\n0,0,1\n1,0,1\n",
            "refused before flight: keyframe 1 (slots.csv): drones 0.000 m apart, closer than the "
            "0.35 m safety distance plus margin: move its slots apart",
        ),
        ("figure.svg", "<svg xmlns='http://www.w3.org/2000/svg'></svg>", "has no path or shape"),
        ("figure.svg", "not svg at all <", "cannot be parsed"),
        (
            "figure.svg",
            USE_FAN_OUT,
            "draws more than 20000 elements, or nests them deeper than 200 levels, once its <use>",
        ),
        ("figure.svg", USE_ITSELF, "draws more than 20000 elements"),
        ("figure.gif", "", "use .svg, .csv or an image (.png, .jpg"),
        ("figure.png", "", "image file"),
        ("figure.png", "", "cannot be decoded: save it as PNG or JPEG"),
    ],
)
def test_bad_formation_files_are_one_line_and_exit_2(
    name: str, text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / name
    path.write_text(text)
    assert main(["fly", "--formation", str(path), "--drones", "3", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert err.count("\n") == 0


@pytest.mark.slow
def test_demo_show_flies_the_bundled_show_moved_turned_and_scaled_by_the_hand(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    args = ["demo", "--show", "ring-star-heart", "--drones", "20", "--headless", "--out", str(out)]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert {"take_off", "formation", "hand_control", "land"} <= set(report["phases_completed"])
    assert report["separation_violations"] == 0
    assert report["geofence_violations"] == 0
    motion = report["formation_motion"]
    assert motion["center_travel_m"] > 1.0
    assert motion["rotation_range_rad"] >= 0.2


def test_an_image_of_a_hair_thin_ring_flies_its_two_outlines_as_one_ring(tmp_path: Path) -> None:
    """A 1 px ring's outer and inner outlines lie on each other; its slots, turned by part of a
    step, alternate between them (it was refused: no size held the drones)."""
    import cv2
    import numpy as np

    image = np.full((300, 300), 255, np.uint8)
    cv2.circle(image, (150, 150), 100, 0, 1)
    ring = tmp_path / "ring.png"
    cv2.imwrite(str(ring), image)
    out = tmp_path / "out"
    args = ["fly", "--formation", str(ring), "--drones", "10", "--headless", "--out", str(out)]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["separation_violations"] == 0
    assert report["zone_size_m"][0] < 10.0  # a ring of 10 drones 0.6 m apart, not a grown one


def test_outlines_on_top_of_each_other_are_refused_before_take_off(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same circle drawn twice: its drones share one outline at any size."""
    circle = '<circle cx="50" cy="50" r="40" fill="none" stroke="black"/>'
    twice = tmp_path / "twice.svg"
    twice.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{circle}{circle}</svg>')
    args = ["fly", "--formation", str(twice), "--drones", "10", "--out", str(tmp_path / "out")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "its outlines lie too close together to hold 10 drones" in err
    assert err.count("\n") == 0
    assert not (tmp_path / "out" / "report.json").exists()


def test_config_refuses_a_gesture_doing_two_things_in_one_mode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "clash.toml"
    path.write_text('[session]\nformation_figure = "two"\n')
    assert main(["config", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "session.formation_figure = 'two' is also session.formation_line" in err
