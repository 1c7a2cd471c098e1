"""``swarmpaint trajectory process``: a good file end to end, and every kind of bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.app.cli import main
from swarmpaint.config import ScreenConfig, ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory.csvio import read_drawn_csv
from swarmpaint.trajectory.processing import geofence_box


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _good_csv(path: Path, palm: bool = False) -> Path:
    t = np.linspace(0.0, 3.0, 91)
    x = 320 + 150 * np.cos(2 * t)
    y = 240 + 150 * np.sin(2 * t)
    rows = ["t_s,x_px,y_px" + (",palm_px" if palm else "")]
    rows += [
        f"{a},{b},{c}" + (f",{120 + 10 * a}" if palm else "")
        for a, b, c in zip(t, x, y, strict=False)
    ]
    return _write(path, "\n".join(rows) + "\n")


@pytest.mark.parametrize("palm", [False, True])
def test_process_writes_equally_spaced_timed_points_inside_the_zone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], palm: bool
) -> None:
    out = tmp_path / "out.csv"
    status = main(
        ["trajectory", "process", str(_good_csv(tmp_path / "in.csv", palm)), "--out", str(out)]
    )
    assert status == 0
    assert "points" in capsys.readouterr().out
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t_s", "x_m", "y_m", "z_m"]
    table = np.array(rows[1:], dtype=float)
    lo, hi = geofence_box(ZoneConfig())
    assert np.all(table[:, 1:] >= lo - 1e-6)
    assert np.all(table[:, 1:] <= hi + 1e-6)
    gaps = np.linalg.norm(np.diff(table[:, 1:], axis=0), axis=1)
    assert gaps.max() <= 0.06
    assert_allclose(np.diff(table[:, 0]) * 0.3, gaps, atol=1e-5)
    assert (np.ptp(table[:, 2]) > 0.05) == palm


def test_method_and_config_options(tmp_path: Path) -> None:
    cfg = _write(tmp_path / "c.toml", "[trajectory]\nspeed_mps = 0.6\n")
    out = tmp_path / "out.csv"
    args = ["trajectory", "process", str(_good_csv(tmp_path / "in.csv")), "--out", str(out)]
    assert main([*args, "--method", "paper", "--config", str(cfg)]) == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    gaps = np.linalg.norm(np.diff(table[:, 1:], axis=0), axis=1)
    assert_allclose(np.diff(table[:, 0]) * 0.6, gaps, atol=1e-5)


BAD = [
    ("t_s,x_px,y_px\n", "at least 2 points, got 0"),
    ("t_s,x_px,y_px\n0,1,1\n", "at least 2 points, got 1"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,nan,2\n", "line 3: x_px = 'nan' is not a number"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,1_0,2\n", "line 3: x_px = '1_0' is not a number"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,1e400,2\n", "line 3: x_px = '1e400' is out of the floating"),
    ("t_s,x_px,y_px\n0,1,1\n0.1," + "9" * 5000 + ",2\n", "line 3: x_px = '99999"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,abc,2\n", "line 3: x_px = 'abc' is not a number"),
    ("t_s,x_px,y_px\n0,1,1\n0.2,2,2\n\n0.2,3,3\n", "line 5: t_s = 0.2 does not increase"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,2,2\n0.2,641,3\n", r"line 4: point \(641.0, 3.0\) px is off"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,2,-1\n", "line 3: point .* off the 640 x 480 px screen"),
    ("t_s,x_px,y_px,palm_px\n0,1,1,100\n0.1,2,2,0\n", "line 3: palm_px = 0 must be positive"),
    ("t_s,x_px,y_px,palm_px\n0,1,1,1e300\n0.1,2,2,9\n", "line 2: palm_px = 1e.300 must be"),
    ("t_s,x_px\n0,1\n0.1,2\n", "line 1: missing column.* y_px"),
    ("t_s,x_px,y_px,x_px\n0,1,1,5\n0.1,2,2,6\n", "line 1: column x_px appears 2 times"),
    ("", "is empty"),
    ("t_s,x_px,y_px\n0,1,1\n0.1,2\n", "line 3: expected 3 values, got 2"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_input_names_what_and_where(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(InputDataError, match=message):
        read_drawn_csv(path, ScreenConfig())


@pytest.mark.parametrize(("text", "message"), BAD[:3])
def test_cli_prints_the_error_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    path = _write(tmp_path / "bad.csv", text)
    out = tmp_path / "out.csv"
    assert main(["trajectory", "process", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "swarmpaint trajectory: error:" in err
    assert "bad.csv" in err
    assert not out.exists()


def test_an_error_found_while_smoothing_names_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    still = _write(tmp_path / "still.csv", "t_s,x_px,y_px\n0,100,100\n1,100,100\n")
    assert main(["trajectory", "process", str(still), "--out", str(tmp_path / "out.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"swarmpaint trajectory: error: {still}: the drawn path has no length")


def test_unknown_method_and_unreadable_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = str(_good_csv(tmp_path / "in.csv"))
    out = str(tmp_path / "out.csv")
    assert main(["trajectory", "process", good, "--out", out, "--method", "kalman"]) == 2
    assert "unknown smoothing method 'kalman'" in capsys.readouterr().err
    assert main(["trajectory", "process", str(tmp_path / "missing.csv"), "--out", out]) == 2
    assert "missing.csv does not exist" in capsys.readouterr().err
    assert main(["trajectory", "process", str(tmp_path), "--out", out]) == 2
    assert "is a directory, not a file" in capsys.readouterr().err
    _write(tmp_path / "bin.csv", "")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00t_s")
    assert main(["trajectory", "process", str(tmp_path / "bin.csv"), "--out", out]) == 2
    assert "bin.csv is a binary file" in capsys.readouterr().err
    (tmp_path / "latin1.csv").write_bytes(b"t_s,x_px,y_px # caf\xe9\n0,1,1\n")
    assert main(["trajectory", "process", str(tmp_path / "latin1.csv"), "--out", out]) == 2
    assert "latin1.csv is not UTF-8 text" in capsys.readouterr().err
    assert main(["trajectory", "process", good, "--out", str(tmp_path)]) == 2
    assert "is a directory, expected a file name" in capsys.readouterr().err


def test_a_byte_order_mark_before_the_header_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbft_s,x_px,y_px\r\n0,10,10\r\n1,100,100\r\n")
    t_s, points_px, palm_px = read_drawn_csv(path, ScreenConfig())
    assert_allclose(t_s, [0.0, 1.0])
    assert_allclose(points_px, [[10.0, 10.0], [100.0, 100.0]])
    assert palm_px is None
