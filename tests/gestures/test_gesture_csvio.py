"""Landmark CSV: round trips with and without z, and errors that name the line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.csvio import header, read_csv, write_csv
from swarmpaint.gestures.types import Gesture


@pytest.mark.parametrize("k", [2, 3])
def test_round_trip_and_append(tmp_path: Path, k: int) -> None:
    rng = np.random.default_rng(0)
    hands = rng.uniform(0, 1, (5, 21, k))
    labels = ["one", "two", "none", "thumbs_up", "okay"]
    path = write_csv(tmp_path / "h.csv", hands[:3], labels[:3])
    write_csv(path, hands[3:], labels[3:], append=True)
    got, got_labels = read_csv(path)
    assert got.shape == (5, 21, k)
    assert_allclose(got, hands, rtol=1e-5)
    assert got_labels == [Gesture(v) for v in labels]
    assert path.read_text().splitlines()[0] == ",".join(header(k == 3))


def _write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


HAND = np.array([0.5, *range(1, 63)], dtype=float).reshape(1, 21, 3)
ROW = ",".join(f"{v:g}" for v in HAND.ravel())
"""A hand whose first value is 0.5 (the cell the tests below spoil) and whose palm is not flat."""


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        (["label,a,b"], r"bad.csv:1: header"),
        ([",".join(header()), "one," + ROW, "wave," + ROW], r"bad.csv:3: unknown label 'wave'"),
        (
            [",".join(header()), "one," + ROW, "", "two,0.5,0.5"],
            r"bad.csv:4: expected a label and 63 values, got 3 cells \(a label and 2 values\)",
        ),
        ([",".join(header()), "five," + ROW.replace("0.5", "x", 1)], r"bad.csv:2: a coordinate"),
        ([",".join(header()), "five," + ROW.replace("0.5", "nan", 1)], r"bad.csv:2: .*finite"),
        ([",".join(header()), "five," + ROW.replace("0.5", "1e308", 1)], r"bad.csv:2: .*beyond"),
        (
            [",".join(header()), "five," + ROW, "five," + ",".join(["0.5"] * 63)],
            r"bad.csv:3: degenerate hand: all palm landmarks coincide \(1 such rows\)",
        ),
        ([",".join(header()), "five," + ROW.replace("0.5", "1_0", 1)], r"bad.csv:2: .*'1_0'"),
        ([",".join(header()), "five," + ROW.replace("0.5", "1e400", 1)], r"bad.csv:2: .*range"),
        ([",".join(header()), "five," + ROW.replace("0.5", "9" * 5000, 1)], r"bad.csv:2: .*long"),
        ([",".join(header(False)), "five," + ROW], r"bad.csv:2: expected a label and 42"),
    ],
)
def test_bad_rows_name_the_line(tmp_path: Path, lines: list[str], message: str) -> None:
    with pytest.raises(InputDataError, match=message):
        read_csv(_write(tmp_path, lines))


def test_missing_empty_and_mismatched_files(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match=r"nope\.csv does not exist"):
        read_csv(tmp_path / "nope.csv")
    with pytest.raises(InputDataError, match="is a directory"):
        read_csv(tmp_path)
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputDataError, match="empty"):
        read_csv(tmp_path / "empty.csv")
    path = write_csv(tmp_path / "xy.csv", np.zeros((1, 21, 2)), ["one"])
    with pytest.raises(InputDataError, match="cannot append"):
        write_csv(path, np.zeros((1, 21, 3)), ["one"], append=True)
    with pytest.raises(ValueError, match="wave"):
        write_csv(tmp_path / "l.csv", np.zeros((1, 21, 3)), ["wave"])


def test_a_byte_order_mark_before_the_header_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + (",".join(header()) + "\r\none," + ROW + "\r\n").encode())
    hands, labels = read_csv(path)
    assert labels == [Gesture.ONE]
    assert_allclose(hands, HAND)
    write_csv(path, HAND, ["two"], append=True)
    assert read_csv(path)[1] == [Gesture.ONE, Gesture.TWO]


def test_binary_and_non_utf8_files_are_named(tmp_path: Path) -> None:
    (tmp_path / "bin.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(InputDataError, match=r"bin\.csv is a binary file"):
        read_csv(tmp_path / "bin.csv")
    (tmp_path / "latin.csv").write_bytes(b"label,caf\xe9\n")
    with pytest.raises(InputDataError, match=r"latin\.csv is not UTF-8 text"):
        read_csv(tmp_path / "latin.csv")
