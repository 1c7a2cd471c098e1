"""The study file: the bundled paper study, refusals of bad files, counterbalanced orders."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.errors import ConfigError
from swarmpaint.study.studyfile import (
    bundled_study_text,
    condition_order,
    load_study,
    parse_study,
    plan,
    williams_square,
)

MINI = """
name = "mini"
[[conditions]]
id = "a"
input = "hand"
control_mode = "drawing"
[[conditions]]
id = "b"
input = "mouse"
control_mode = "drawing"
[[tasks]]
kind = "tracing"
conditions = ["a", "b"]
items = ["square"]
"""


def test_the_bundled_study_is_the_papers() -> None:
    study = parse_study(bundled_study_text())
    assert study.name == "paper"
    assert study.keep_best == 3
    assert study.condition_ids == ["hand-drawing", "mouse-drawing", "hand-formation"]
    tracing, targeting = study.tasks
    assert (tracing.items, tracing.repetitions, tracing.size_m) == (
        ("square", "circle", "triangle"), 5, 1.0,
    )  # fmt: skip
    assert (targeting.items, targeting.repetitions, targeting.n_drones) == (
        ("line", "triangle"),
        2,
        3,
    )
    assert study.questionnaire.scale == "likert7"
    assert not study.questionnaire.weighted
    assert [i.id for i in study.questionnaire.likert] == ["intuitiveness"]
    trials = plan(study, 0)
    assert len(trials) == 2 * 3 * 5 + 2 * 2
    assert Counter(t.condition.id for t in trials) == {
        "hand-drawing": 15, "mouse-drawing": 15, "hand-formation": 4,
    }  # fmt: skip
    assert [t.index for t in trials] == list(range(len(trials)))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("", "colour = 1\n"), "the top level: unknown key 'colour'; allowed:"),
        (('input = "mouse"', 'input = "pen"'), r"conditions\[1\].input = 'pen': allowed values are hand, mouse"),
        (('conditions = ["a", "b"]', 'conditions = ["a", "c"]'), r"tasks\[0\].conditions names 'c', which is no condition"),
        (('items = ["square"]', 'items = ["hexagon"]'), r"'hexagon' is not a tracing item; allowed: square, circle, triangle"),
        (('items = ["square"]', 'items = ["square"]\nrepetitions = 0'), r"tasks\[0\].repetitions = 0: expected a whole number from 1"),
        (('name = "mini"', 'name = "mini"\norder = "sorted"'), "order = 'sorted': allowed values are latin_square, fixed, random"),
        (('name = "mini"', 'name = "mini"\nkeep_best = -1'), "keep_best = -1: expected a whole number from 0"),
        (('id = "b"', 'id = "a"'), "the id 'a' is used twice"),
        (('control_mode = "drawing"\n[[conditions]]', 'control_mode = "formation"\n[[conditions]]'), r"tasks\[0\] \(tracing\) runs under 'a', whose control_mode is 'formation'"),
        (('items = ["square"]', 'items = ["paths/none.csv"]'), r"tracing item 'paths/none.csv': drawn path .*none.csv does not exist"),
        (("[[tasks]]", "[questionnaire]\nscale = \"ten\"\n[[tasks]]"), "questionnaire.scale = 'ten': allowed values are likert7, nasa"),
        (("[[tasks]]", "[questionnaire]\nlikert = [\"joy\"]\n[[tasks]]"), "'joy' is not a built-in item"),
        (("name", "name = "), "is not valid TOML"),
        (('name = "mini"', 'name = "mini\\nstudy"'), r"name = 'mini\\nstudy': give one line"),
        (('id = "b"', 'id = "ü²"'), r"conditions\[1\].id = 'ü²': expected 1-40 letters"),
        (("[[tasks]]", "[questionnaire]\nlikert = 5\n[[tasks]]"), r"questionnaire.likert must be a list of item ids, .* got 5"),
        (("[[tasks]]", "[questionnaire]\nlikert = \"intuitiveness\"\n[[tasks]]"), "questionnaire.likert must be a list of item ids"),
        (("[[tasks]]", "[[questionnaire.items]]\nid = \"Ease\"\ntext = \"Easy?\"\n[[tasks]]"), r"questionnaire.items\[0\]: questionnaire item id 'Ease' is not valid"),
        (("[[tasks]]", "[[questionnaire.items]]\nid = \"mental\"\ntext = \"Hard?\"\n[[tasks]]"), r"questionnaire.items\[0\]: .*'mental' is a TLX subscale"),
        (("[[tasks]]", f"[[questionnaire.items]]\nid = \"ease\"\ntext = \"{'x' * 2001}\"\n[[tasks]]"), r"questionnaire.items\[0\]: .* text must be text of 1 to 2000"),
        (("", "a = " + "[" * 5000 + "]" * 5000 + "\n"), "is nested too deeply to be a study file"),
        (('items = ["square"]', 'items = ["square"]\nsize_m = 1.0\n[[tasks]]\nkind = "tracing"\nconditions = ["b"]\nitems = ["circle", "square"]\nsize_m = 0.5'), r"tasks\[1\].items: 'square' is an item of tasks\[0\] too, both under condition 'b'"),
    ],
)  # fmt: skip
def test_a_bad_study_file_is_one_line_naming_the_key(
    tmp_path: Path, edit: tuple[str, str], message: str
) -> None:
    old, new = edit
    text = MINI.replace(old, new, 1) if old else new + MINI
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message) as info:
        load_study(path)
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value)


def test_path_files_stored_under_one_name_in_one_condition_are_refused(tmp_path: Path) -> None:
    """``a/p.csv`` and ``b/p.csv`` would both be stored as item ``p``: the second trial was
    refused by the database after it was flown, and skipped on every resume."""
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "p.csv").write_text("t_s,x_px,y_px\n0,10,10\n1,200,200\n")
    text = MINI.replace('items = ["square"]', 'items = ["a/p.csv", "square"]') + (
        '[[tasks]]\nkind = "tracing"\nconditions = ["a"]\nitems = ["b/p.csv"]\n'
    )
    with pytest.raises(ConfigError, match=r"'b/p.csv' \(stored as 'p'\) is an item of tasks\[0\]"):
        parse_study(text, tmp_path)
    # under different conditions the same name is fine
    study = parse_study(text.replace('conditions = ["a", "b"]', 'conditions = ["b"]'), tmp_path)
    names = [(t.condition.id, t.item) for t in plan(study, 0)]
    assert sorted(names) == [("a", "p"), ("b", "p"), ("b", "square")]


def test_a_path_file_item_is_read_with_the_drawn_path_reader(tmp_path: Path) -> None:
    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "zigzag.csv").write_text(
        "t_s,x_px,y_px\n0,160,240\n1,320,120\n2,480,240\n", encoding="utf-8"
    )
    path = tmp_path / "s.toml"
    path.write_text(
        MINI.replace('items = ["square"]', 'items = ["square", "paths/zigzag.csv"]'),
        encoding="utf-8",
    )
    study = load_study(path)
    truth = study.path_files["paths/zigzag.csv"]
    np.testing.assert_allclose(truth[:, 0], [-0.5, 0.0, 0.5])  # Eq. 1: 640 px -> 2 m
    np.testing.assert_allclose(truth[:, 2], [1.0, 1.5, 1.0])
    assert [t.item for t in plan(study, 0)] == ["square", "zigzag", "square", "zigzag"]
    (tmp_path / "paths" / "zigzag.csv").write_text("t_s,x_px,y_px\n0,160,oops\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"zigzag.csv, line 2: y_px = 'oops' is not a number"):
        load_study(path)


@settings(deadline=None)
@given(st.integers(1, 9))
def test_the_latin_square_puts_each_condition_once_in_each_position(n: int) -> None:
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 or n == 1 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for position in range(n):
        counts = Counter(row[position] for row in rows)
        assert set(counts.values()) == {len(rows) // n}


@settings(deadline=None)
@given(st.integers(2, 9))
def test_the_latin_square_balances_first_order_carry_over(n: int) -> None:
    rows = williams_square(n)
    pairs = Counter((row[k], row[k + 1]) for row in rows for k in range(n - 1))
    expected = 1 if n % 2 == 0 else 2
    assert len(pairs) == n * (n - 1)
    assert set(pairs.values()) == {expected}


def test_orders_by_participant() -> None:
    study = parse_study(bundled_study_text())
    orders = [[c.id for c in condition_order(study, k)] for k in range(6)]
    assert len({tuple(o) for o in orders}) == 6  # 3 conditions: the square and its mirror
    assert orders[6 % 6] == [c.id for c in condition_order(study, 6)]
    fixed = parse_study(MINI.replace('name = "mini"', 'name = "mini"\norder = "fixed"'))
    assert [c.id for c in condition_order(fixed, 5)] == ["a", "b"]
    shuffled = parse_study(MINI.replace('name = "mini"', 'name = "mini"\norder = "random"'))
    seen = {tuple(c.id for c in condition_order(shuffled, k)) for k in range(20)}
    assert seen == {("a", "b"), ("b", "a")}
    assert condition_order(shuffled, 3) == condition_order(shuffled, 3)
