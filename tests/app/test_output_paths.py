"""Every command checks where it will write before it does its work, and says so in one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarmpaint.app.cli import main


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    """An existing file where a folder is expected."""
    path = tmp_path / "taken"
    path.write_text("not a folder\n", encoding="utf-8")
    return path


def _one_line_error(capsys: pytest.CaptureFixture[str], needle: str) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert needle in lines[0]
    assert "Traceback" not in captured.err
    return captured.out


@pytest.mark.parametrize(
    "args",
    [
        ["fly", "--drones", "1", "--headless", "--out", "{file}"],
        ["demo", "--headless", "--out", "{file}"],
        ["gestures", "train", "--synthetic", "10", "--epochs", "1", "--report", "{file}"],
    ],
)
def test_a_file_given_as_report_folder_fails_before_the_run(
    a_file: Path, capsys: pytest.CaptureFixture[str], args: list[str]
) -> None:
    argv = [a.replace("{file}", str(a_file)) for a in args]
    assert main(argv) == 2
    _one_line_error(capsys, f"report folder {a_file} is a file, expected a folder")
    assert a_file.read_text(encoding="utf-8") == "not a folder\n"


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (["landmarks", "--video", "{missing}", "--out", "{out}"], "recording"),
        (["demo", "--record-script", "{out}"], "recording"),
        (
            ["gestures", "train", "--synthetic", "10", "--epochs", "1", "--out", "{out}"],
            "gesture model",
        ),
        (["gestures", "combine", "--models", "{missing}", "--out", "{out}"], "gesture model"),
        (["trajectory", "process", "{missing}", "--out", "{out}"], "processed path"),
        (["run", "--no-browser", "--port", "0", "--record", "{out}"], "recording"),
        (["hand-model", "build", "--from-wheel", "{missing}", "--out", "{out}"], "hand model"),
    ],
)
def test_an_output_file_inside_a_file_fails_before_the_run(
    a_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], what: str
) -> None:
    out = a_file / "out.bin"
    argv = [a.replace("{out}", str(out)).replace("{missing}", str(tmp_path / "no")) for a in args]
    assert main(argv) == 2
    printed = _one_line_error(capsys, f"cannot write {what} {out}: {a_file} is a file")
    assert "operator screen" not in printed


def test_a_folder_given_as_output_file_is_named_a_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo", "--record-script", str(tmp_path)]) == 2
    _one_line_error(capsys, f"recording {tmp_path} is a directory, expected a file name")


def test_too_many_drones_fail_before_the_screen_is_served(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["demo", "--drones", "17", "--no-browser", "--port", "0"]) == 2
    printed = _one_line_error(capsys, "17 drones at 0.5 m spacing do not fit")
    assert "http://" not in printed


@pytest.mark.parametrize(
    "args",
    [
        ["demo", "--headless", "--out", "{dir}"],
        ["demo", "--no-browser", "--port", "0"],
        ["run", "--no-browser", "--port", "0"],
    ],
)
def test_a_bad_gesture_model_fails_before_the_fleet_or_the_screen_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str]
) -> None:
    """The fleet and the screen started first: the address, "leaving the fleet block on
    ModelError: landing every drone" and a camera warning came before the error."""
    bad = tmp_path / "personal.npz"
    bad.write_bytes(b"PK\x03\x04 cut short")
    argv = [a.replace("{dir}", str(tmp_path / "out")) for a in args]
    assert main([*argv, "--model", str(bad)]) == 2
    printed = _one_line_error(capsys, f"gesture model {bad} is a damaged or foreign .npz file")
    assert "http://" not in printed
    assert not list(tmp_path.glob("out/*"))  # no report of a run that never started


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (["replay", "{in}", "--headless", "--out", "{dir}", "--record", "{in}"], "recording"),
        (["replay", "{in}", "--convert", "--out", "{in}"], "recording"),
        (["trajectory", "process", "{in}", "--out", "{in}"], "processed path"),
        (
            ["calibrate", "--recording", "{x}", "--model", "{in}", "--out", "{in}"],
            "personal gesture model",
        ),
        (["gestures", "combine", "--models", "{x}", "{in}", "--out", "{in}"], "gesture model"),
        (["calibrate", "--recording", "{in}", "--out", "{in}"], "personal gesture model"),
        (["landmarks", "--video", "{in}", "--out", "{in}"], "recording"),
        (["gestures", "train", "--data", "{in}", "--out", "{in}"], "gesture model"),
    ],
)
def test_an_output_that_is_the_input_file_is_refused_and_the_input_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], what: str
) -> None:
    source = tmp_path / ("drawn.csv" if "trajectory" in args or "train" in args else "session.mcap")
    if "--model" in args or "--models" in args:
        source = tmp_path / "base.npz"  # the operator's base model
    source.write_bytes(b"the operator's only copy\n")
    argv = [a.replace("{in}", str(source)).replace("{dir}", str(tmp_path / "r")) for a in args]
    argv = [a.replace("{x}", str(tmp_path / "other")) for a in argv]
    assert main(argv) == 2
    _one_line_error(capsys, f"{what} {source} is the input file {source}: give another name")
    assert source.read_bytes() == b"the operator's only copy\n"


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_an_output_folder_that_cannot_be_made_is_named_once(
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = Path("/proc/self/swarmpaint-out/path.csv")  # /proc refuses new folders, even to root
    assert main(["trajectory", "process", "missing.csv", "--out", str(out)]) == 2
    _one_line_error(capsys, f"cannot write to the folder of processed path {out}: ")
