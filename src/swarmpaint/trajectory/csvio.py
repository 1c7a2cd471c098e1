"""CSV files of drawn and processed paths, for ``swarmpaint trajectory process``.

A drawn path has a header row naming at least ``t_s,x_px,y_px`` (any order; ``palm_px`` optional,
other columns ignored) and one sample per row: time in seconds, screen pixels (x right, y down).
A processed path is written as ``t_s,x_m,y_m,z_m`` (world frame: x right, y depth, z up).
Every problem is an :class:`~swarmpaint.errors.InputDataError` that names the file and the line.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import numpy.typing as npt

from swarmpaint.config import ScreenConfig
from swarmpaint.errors import InputDataError
from swarmpaint.files import atomic_write, read_csv_rows
from swarmpaint.parsing import parse_number
from swarmpaint.trajectory.processing import validate_drawn
from swarmpaint.trajectory.types import TimedPath

Array = npt.NDArray[np.float64]

REQUIRED_COLUMNS: tuple[str, ...] = ("t_s", "x_px", "y_px")
OUTPUT_COLUMNS: tuple[str, ...] = ("t_s", "x_m", "y_m", "z_m")


def _number(text: str, path: Path, line: int, column: str) -> float:
    try:
        return parse_number(text)
    except InputDataError as exc:
        raise InputDataError(f"{path}, line {line}: {column} = {exc}") from None


def _columns(header: list[str], path: Path) -> dict[str, int]:
    names = [h.strip() for h in header]
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise InputDataError(
            f"{path}, line 1: missing column(s) {', '.join(missing)}; the header has "
            f"{', '.join(names) or 'nothing'} and needs {','.join(REQUIRED_COLUMNS)}[,palm_px]"
        )
    wanted = [*REQUIRED_COLUMNS, "palm_px"]
    twice = [name for name in wanted if names.count(name) > 1]
    if twice:
        raise InputDataError(
            f"{path}, line 1: column {twice[0]} appears {names.count(twice[0])} times; keep one"
        )
    return {name: names.index(name) for name in wanted if name in names}


def read_drawn_csv(path: str | Path, screen: ScreenConfig) -> tuple[Array, Array, Array | None]:
    """``(t_s (n,), points_px (n, 2), palm_px (n,) or None)`` from a CSV, checked on ``screen``."""
    p = Path(path)
    rows = read_csv_rows(p, "drawn path")
    if not rows:
        raise InputDataError(f"{p} is empty: expected a header row {','.join(REQUIRED_COLUMNS)}")
    index = _columns(rows[0], p)
    data: list[list[float]] = []
    lines: list[int] = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) <= max(index.values()):
            raise InputDataError(
                f"{p}, line {line}: expected {len(rows[0])} values, got {len(row)}"
            )
        data.append([_number(row[i], p, line, name) for name, i in index.items()])
        lines.append(line)
    values = np.asarray(data, dtype=np.float64).reshape(-1, len(index))
    palm = values[:, 3] if "palm_px" in index else None
    try:
        return validate_drawn(values[:, 0], values[:, 1:3], palm, screen, line_numbers=lines)
    except InputDataError as exc:
        raise InputDataError(f"{p}: {exc}") from exc


def write_path_csv(path: str | Path, path_m: TimedPath) -> None:
    """Write a timed path as ``t_s,x_m,y_m,z_m`` rows (six decimals: microseconds, micrometres)."""
    table = np.column_stack([path_m.t_s, path_m.points_m])
    with atomic_write(path, "w", "processed path") as fh:
        writer = csv.writer(fh)
        writer.writerow(OUTPUT_COLUMNS)
        writer.writerows([[f"{v:.6f}" for v in row] for row in table])
