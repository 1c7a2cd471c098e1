"""Bad input gives one line and exit status 2; a normal run prints no native library noise."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from swarmpaint.app.cli import build_parser, main

COMMAND = [sys.executable, "-m", "swarmpaint.app.cli"]


def _classify(image: Path, hand_model: Path, *flags: str) -> subprocess.CompletedProcess[str]:
    args = ["gestures", "classify", "--image", str(image), "--hand-model", str(hand_model)]
    return subprocess.run(
        [*COMMAND, *flags, *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_a_normal_run_prints_no_native_library_noise(
    fixtures_dir: Path, hand_model_path: Path
) -> None:
    image = fixtures_dir / "photos" / "hand_landmarker_test_image.jpg"
    quiet = _classify(image, hand_model_path)
    assert quiet.returncode == 0, quiet.stderr
    assert "1 hand(s)" in quiet.stdout
    assert quiet.stderr == ""
    loud = _classify(image, hand_model_path, "-vv")
    assert loud.returncode == 0
    assert "TensorFlow Lite" in loud.stderr or "W0000" in loud.stderr


def test_errors_still_reach_the_terminal_when_native_noise_is_silenced(tmp_path: Path) -> None:
    result = subprocess.run(
        [*COMMAND, "gestures", "classify", "--image", str(tmp_path / "absent.jpg")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"swarmpaint gestures: error: image file {tmp_path / 'absent.jpg'} does not exist"
    ]


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_a_truncated_jpeg_is_an_error_not_zero_hands(
    fixtures_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = (fixtures_dir / "photos" / "hand_landmarker_test_image.jpg").read_bytes()
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(data[: len(data) // 2])
    assert main(["gestures", "classify", "--image", str(cut)]) == 2
    assert "cut.jpg is truncated" in _one_line(capsys)
    png = tmp_path / "cut.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00\x00\x00\rIHDR" + b"\x00" * 20)
    assert main(["gestures", "classify", "--image", str(png)]) == 2
    assert "cut.png is truncated" in _one_line(capsys)


def test_a_folder_given_as_image_or_video_is_named_a_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["gestures", "classify", "--image", str(tmp_path)]) == 2
    assert f"image file {tmp_path} is a directory, not a file" in _one_line(capsys)
    out = str(tmp_path / "r.jsonl")
    assert main(["landmarks", "--video", str(tmp_path), "--out", out]) == 2
    assert f"video file {tmp_path} is a directory, not a file" in _one_line(capsys)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["gestures", "eval", "--data", "x.csv", "--min-confidence", "nan"], "'nan' is not a"),
        (["gestures", "eval", "--data", "x.csv", "--min-confidence", "5"], "range is [0.0, 1.0]"),
        (["gestures", "eval", "--data", "x.csv", "--min-confidence", "inf"], "'inf' is not a"),
        (["demo", "--headless", "--drones", "1_0"], "'1_0' is not a number"),
        (["gestures", "train", "--epochs", "\u0663"], "'\u0663' is not a number"),
        (["demo", "--headless", "--drones", "0"], "swarm.n_drones = 0: allowed range"),
        (["fly", "--drones", "2.5"], "swarm.n_drones = 2.5: expected a whole number"),
        (["demo", "--port", "70000"], "value = 70000: allowed range is [0, 65535]"),
        (["gestures", "train", "--none-factor", "1e400"], "out of the floating-point range"),
        # an empty path is the current folder to Python: fly would write its report there
        (["fly", "--out", ""], "--out is empty: give a value"),
        (["config", "--config", " "], "--config is empty: give a value"),
        # named by its command: `swarmpaint: error: unrecognized arguments` did not say which
        (["fly", "--bogus"], "fly: error: unrecognized arguments: --bogus (see swarmpaint fly"),
        (["gestures", "train", "-x"], "swarmpaint gestures train: error: unrecognized arguments"),
        (["show", "check", ""], "swarmpaint show check: error: FILE.toml is empty"),
        # the recording is the source: a camera named as well was silently ignored
        (
            ["calibrate", "--recording", "r.jsonl", "--camera", "0", "--out", "m.npz"],
            "--camera: not allowed with argument --recording",
        ),
    ],
)
def test_numeric_flags_are_checked_like_config_fields(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    line = _one_line(capsys)
    assert needle in line
    assert line.startswith(f"swarmpaint {argv[0]}")


def test_no_flag_parses_numbers_with_the_lenient_builtins() -> None:
    """``type=float`` accepts nan, inf and 1_0; every numeric flag uses the config's checked types."""
    import ast

    package = Path(__file__).resolve().parents[2] / "src" / "swarmpaint"
    lenient = []
    for path in sorted(package.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument":
                for kw in node.keywords:
                    if kw.arg == "type" and getattr(kw.value, "id", "") in {"int", "float"}:
                        lenient.append(f"{path.relative_to(package)}:{node.lineno}")
    assert lenient == []


def _config_toml(stdout: Any, **options: Any) -> subprocess.CompletedProcess[str]:
    """``swarmpaint config --toml`` in a process of its own, its output to ``stdout``."""
    return subprocess.run(
        [sys.executable, "-m", "swarmpaint.app.cli", "config", "--toml"],
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        **options,
    )


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_standard_output_on_a_full_disk_is_one_line_and_status_2() -> None:
    """`config --toml > /dev/full` ended in a traceback (and a closed pipe in one as Python exited)."""
    with open("/dev/full", "w") as full:
        done = _config_toml(full)
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "swarmpaint config: error: cannot write the output: No space left on device"
    )


def test_a_reader_that_stops_early_ends_the_command_quietly() -> None:
    """`swarmpaint config | head -1` printed an error line: a closed pipe is the reader's choice."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader has gone before the first line is written
    try:
        done = _config_toml(write_end)
    finally:
        os.close(write_end)
    assert done.returncode == 128 + signal.SIGPIPE
    assert done.stderr == ""


@pytest.mark.parametrize(
    ("argv", "verbose"),
    [
        (["fly"], 0),
        (["-v", "fly"], 1),
        (["fly", "-vv"], 2),
        (["fly", "--verbose"], 1),
        (["gestures", "eval", "-v", "--data", "x.csv"], 1),
        (["crazyflie", "scan", "-vv"], 2),
    ],
)
def test_verbose_goes_before_or_after_the_command(argv: list[str], verbose: int) -> None:
    assert build_parser().parse_args(argv).verbose == verbose


def test_a_command_started_with_its_output_closed_runs_without_a_traceback(tmp_path: Path) -> None:
    """`swarmpaint fly ... >&-` did its work, then failed on flushing a missing stdout."""
    done = _config_toml(subprocess.DEVNULL, preexec_fn=lambda: os.close(1))  # the shell's >&-
    assert done.returncode == 0
    assert done.stderr == ""
