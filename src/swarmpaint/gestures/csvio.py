"""Landmark CSV files: labelled hands for training and evaluation (issue 3's format).

A header row, then one hand per row: ``label`` followed by ``x0,y0,z0,...,x20,y20,z20`` (63 values)
or ``x0,y0,...,x20,y20`` (42 values, no z). Labels are gesture names (``one two three four five
okay rock thumbs_up none``). Coordinates are in image orientation (y down), in normalized image
units or any translation and scale of them; the features normalize both away. Every malformed row
raises :class:`InputDataError` naming the file and the line.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.files import atomic_write, read_bytes, read_csv_rows
from swarmpaint.gestures.features import degenerate
from swarmpaint.gestures.types import Gesture
from swarmpaint.parsing import parse_number
from swarmpaint.perception.types import MAX_COORDINATE, N_LANDMARKS

FloatArray = npt.NDArray[np.float64]
_LABELS = ", ".join(g.value for g in Gesture)


def header(with_z: bool = True) -> list[str]:
    """The header row for 63 (``with_z``) or 42 values."""
    axes = "xyz" if with_z else "xy"
    return ["label"] + [f"{a}{i}" for i in range(N_LANDMARKS) for a in axes]


def write_csv(
    path: str | Path,
    landmarks: npt.ArrayLike,
    labels: Sequence[str] | Iterable[str],
    append: bool = False,
) -> Path:
    """Write hands (m, 21, 2|3) with their labels; ``append`` adds rows to an existing file."""
    arr = np.asarray(landmarks, float)
    names = [str(Gesture(v)) for v in labels]
    if arr.ndim != 3 or arr.shape[1] != N_LANDMARKS or arr.shape[2] not in (2, 3):
        raise InputDataError(f"landmarks of shape {arr.shape}: expected (m, 21, 2|3)")
    if len(names) != arr.shape[0]:
        raise InputDataError(f"{len(names)} labels for {arr.shape[0]} hands")
    out = Path(path)
    with_z = arr.shape[2] == 3
    old = _existing(out) if append else []
    if old:
        width = _read_header(out, old[0], 1)
        if width != arr.shape[2]:
            raise InputDataError(f"{out} holds {width}-D landmarks; cannot append {arr.shape[2]}-D")
    out.parent.mkdir(parents=True, exist_ok=True)
    kept = read_bytes(out, "landmark CSV") if old else b""
    with atomic_write(out, "w", "landmark CSV") as fh:
        fh.write(kept.decode("utf-8-sig"))
        if kept and not kept.endswith(b"\n"):
            fh.write("\r\n")
        writer = csv.writer(fh)
        if not old:
            writer.writerow(header(with_z))
        for name, hand in zip(names, arr, strict=True):
            writer.writerow([name, *(f"{v:.6g}" for v in hand.ravel())])
    return out


def _existing(path: Path) -> list[list[str]]:
    """The rows of an existing non-empty CSV to append to, else none."""
    if not path.exists() or (path.is_file() and path.stat().st_size == 0):
        return []
    return read_csv_rows(path, "landmark CSV")


def _read_header(path: Path, row: list[str], line: int) -> int:
    cells = [c.strip().lower() for c in row]
    for k in (3, 2):
        if cells == header(k == 3):
            return k
    raise InputDataError(
        f"{path}:{line}: header must be 'label,x0,y0,z0,...,z20' (63 values) or "
        f"'label,x0,y0,...,y20' (42 values), got {','.join(row[:4])}..."
    )


def _parse_row(
    path: Path, row: list[str], line: int, k: int, aliases: Mapping[str, Gesture]
) -> tuple[Gesture, FloatArray]:
    n = N_LANDMARKS * k
    if len(row) != n + 1:
        raise InputDataError(
            f"{path}:{line}: expected a label and {n} values, got {len(row)} cells (a label "
            f"and {max(len(row) - 1, 0)} values)"
        )
    name = row[0].strip().lower()
    try:
        label = aliases[name] if name in aliases else Gesture(name)
    except ValueError:
        raise InputDataError(
            f"{path}:{line}: unknown label {row[0]!r}; use one of {_LABELS}"
        ) from None
    try:
        values = np.array([parse_number(c) for c in row[1:]])
    except InputDataError as exc:
        raise InputDataError(f"{path}:{line}: a coordinate is not a finite number: {exc}") from None
    if (np.abs(values) > MAX_COORDINATE).any():
        raise InputDataError(
            f"{path}:{line}: a coordinate is beyond ±{MAX_COORDINATE:g}; is the file damaged?"
        )
    return label, values.reshape(N_LANDMARKS, k)


def read_csv(
    path: str | Path, aliases: Mapping[str, Gesture] | None = None
) -> tuple[FloatArray, list[Gesture]]:
    """Hands (m, 21, 3) or (m, 21, 2) and their labels (m,); blank lines are skipped.

    ``aliases`` maps extra label names (lower case) to gestures, e.g. a data set's own names.
    """
    p = Path(path)
    rows = read_csv_rows(p, "landmark CSV")
    if not rows:
        raise InputDataError(f"{p} is empty; expected a header row and one hand per row")
    k = _read_header(p, rows[0], 1)
    hands, labels, lines = [], [], []
    for line, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        label, hand = _parse_row(p, row, line, k, aliases or {})
        hands.append(hand)
        labels.append(label)
        lines.append(line)
    if not hands:
        return np.zeros((0, N_LANDMARKS, k)), labels
    arr = np.array(hands)
    bad = np.flatnonzero(degenerate(arr))
    if len(bad):
        raise InputDataError(
            f"{p}:{lines[bad[0]]}: degenerate hand: all palm landmarks coincide ({len(bad)} "
            "such rows); drop those rows"
        )
    return arr, labels
