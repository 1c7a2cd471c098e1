"""The real-hands corpus loader: sources kept apart, extra labels mapped, bad folders refused."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from swarmpaint.errors import InputDataError
from swarmpaint.gestures import training
from swarmpaint.gestures.csvio import write_csv
from swarmpaint.gestures.realdata import load_real_hands

HEADER = ",".join(["label"] + [f"{a}{i}" for i in range(21) for a in "xy"])


def _source(root: Path, name: str, seed: int, n: int = 4) -> int:
    data = training.synthetic_hands(n, seed=seed, n_people=2)
    write_csv(root / f"{name}.csv", data.landmarks[..., :2], list(data.labels))
    return len(data.labels)


def test_sources_are_kept_apart_and_extra_labels_mapped(tmp_path: Path) -> None:
    n_a, n_b = _source(tmp_path, "a__one", 1), _source(tmp_path, "b__two", 2)
    hand = ",".join(f"{0.01 * i:g}" for i in range(42))
    (tmp_path / "extra").mkdir()
    (tmp_path / "extra" / "b__two.extra.csv").write_text(
        f"{HEADER}\nthree_tim,{hand}\nily,{hand}\nILY,{hand}\n"
    )
    real = load_real_hands(tmp_path)
    assert real.sources == ("a__one", "b__two")
    assert len(real.source(0).labels) == n_a
    assert len(real.source(1).labels) == n_b + 3
    assert Counter(real.source(1).labels[-3:].tolist()) == {"three": 1, "none": 2}
    # the convention each extra row stood for, kept for training; "" for the recorders' classes
    assert real.hands.conventions.tolist() == [""] * (n_a + n_b) + ["three_tim", "ily", "ily"]
    assert real.without(0).conventions.tolist()[-3:] == ["three_tim", "ily", "ily"]
    assert real.hands.landmarks.shape[1:] == (21, 2)
    rest = real.without(0)
    assert set(rest.person.tolist()) == {1}
    assert len(rest.labels) + len(real.source(0).labels) == len(real.hands.labels)


def test_bad_corpora_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match="is not a folder"):
        load_real_hands(tmp_path / "nope")
    with pytest.raises(InputDataError, match=r"holds no \.csv files"):
        load_real_hands(tmp_path)
    (tmp_path / "x.csv").write_text(f"{HEADER}\nwave,{','.join(['0'] * 42)}\n")
    with pytest.raises(InputDataError, match=r"x\.csv:2: unknown label 'wave'"):
        load_real_hands(tmp_path)


@pytest.mark.fixtures
def test_the_real_corpus_matches_its_readme(real_hands_dir: Path) -> None:
    """29 sources; the README's per-label totals plus the extra three_tim and ily rows."""
    real = load_real_hands(real_hands_dir)
    assert len(real.sources) == 29
    counts = Counter(real.hands.labels.tolist())
    main = {"one": 1036, "two": 4665, "four": 1332, "five": 1926, "okay": 445, "rock": 627}
    assert {k: counts[k] for k in main} == main
    assert counts["thumbs_up"] == 1661
    assert counts["three"] > 728
    assert counts["none"] > 2897
    assert np.isfinite(real.hands.landmarks).all()
