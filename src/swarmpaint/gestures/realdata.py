"""Real hand landmarks for training and validation, kept apart by source (paper III.B, IV).

A corpus is a folder with one landmark CSV per source (``<owner>__<repo>.csv``: one person or
team, one webcam, recorded as bursts of frames) in the 42-value format of
:mod:`swarmpaint.gestures.csvio`, and optionally ``extra/<name>.extra.csv`` with rows of the same
source whose label is a convention: ``three_tim`` (thumb + index + middle, the other common
"three", which SwarmPaint counts as three) and ``ily`` ("I love you": thumb + index + little,
which is not rock and must stay ``none``). Rows inside a source are strongly correlated, so every
split is by source (:meth:`RealHands.without`), never by row.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarmpaint.errors import InputDataError
from swarmpaint.files import read_csv_rows
from swarmpaint.gestures import csvio
from swarmpaint.gestures.training import LabelledHands
from swarmpaint.gestures.types import Gesture

REAL_ALIASES: dict[str, Gesture] = {"three_tim": Gesture.THREE, "ily": Gesture.NONE}
"""Label names of the ``extra/`` files and the gestures they stand for."""


@dataclass(frozen=True)
class RealHands:
    """Real hands (``hands.person`` is the index of the source in ``sources``)."""

    hands: LabelledHands
    sources: tuple[str, ...]

    def source(self, index: int) -> LabelledHands:
        """The hands of source ``index``."""
        return self.hands.take(self.hands.person == index)

    def without(self, index: int) -> LabelledHands:
        """Every hand except those of source ``index``."""
        return self.hands.take(self.hands.person != index)


def load_real_hands(directory: str | Path) -> RealHands:
    """Every source of the corpus in ``directory`` (its ``*.csv`` files, sorted by name)."""
    root = Path(directory)
    if not root.is_dir():
        raise InputDataError(
            f"real hand corpus {root} is not a folder; give the folder that holds one landmark "
            "CSV per source"
        )
    files = sorted(root.glob("*.csv"))
    if not files:
        raise InputDataError(f"real hand corpus {root} holds no .csv files")
    landmarks, labels, person, conventions = [], [], [], []
    for index, path in enumerate(files):
        extra = root / "extra" / f"{path.stem}.extra.csv"
        for part in (path, extra) if extra.is_file() else (path,):
            hands, names = csvio.read_csv(part, REAL_ALIASES)
            landmarks.append(hands[..., :2])
            labels.append(np.array([g.value for g in names], dtype=np.str_))
            person.append(np.full(len(names), index))
            conventions.append(
                _conventions(part, len(names)) if part == extra else [""] * len(names)
            )
    data = LabelledHands(
        np.concatenate(landmarks),
        np.concatenate(labels),
        np.concatenate(person),
        np.concatenate(conventions).astype(np.str_),
    )
    if len(data.labels) == 0:
        raise InputDataError(f"real hand corpus {root} holds no hands")
    return RealHands(data, tuple(p.stem for p in files))


def _conventions(path: Path, hands: int) -> list[str]:
    """The label names of an ``extra/`` file's rows (``three_tim``, ``ily``), in file order."""
    lines = read_csv_rows(path, "landmark CSV")[1:]
    names = [row[0].strip().lower() for row in lines if any(c.strip() for c in row)]
    if len(names) != hands:
        raise InputDataError(f"{path}: {len(names)} labelled rows but {hands} hands were read")
    return names
