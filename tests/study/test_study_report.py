"""The study report: tables, statistics and figures from a study database with known numbers."""

from __future__ import annotations

import itertools
import re
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpaint.errors import InputDataError
from swarmpaint.experiments.tracing_model import TraceShape, shape_polyline
from swarmpaint.study import figures, stats
from swarmpaint.study.db import StudyDB, TrialRecord
from swarmpaint.study.report import read_study, table_i, write_report

STUDY_TOML = """
name = "known"
[questionnaire]
scale = "likert7"
[[conditions]]
id = "hand-drawing"
input = "hand"
control_mode = "drawing"
[[conditions]]
id = "mouse-drawing"
input = "mouse"
control_mode = "drawing"
[[conditions]]
id = "hand-formation"
input = "hand"
control_mode = "formation"
[[tasks]]
kind = "tracing"
conditions = ["hand-drawing", "mouse-drawing"]
items = ["square", "circle", "triangle"]
[[tasks]]
kind = "targeting"
conditions = ["hand-formation"]
items = ["line", "triangle"]
"""
SHAPES = ("square", "circle", "triangle")
PATTERNS = ("line", "triangle")
TRACING = {"hand-drawing": "hand", "mouse-drawing": "mouse"}
LIKERT = (*stats.TLX_SUBSCALES, "intuitiveness")
FORMATION_TARGETS_M = {
    "line": np.array([[-0.5, 0.6, 0.0], [0.0, 0.3, 0.0], [0.5, 0.0, 0.0]]),
    "triangle": np.array([[-0.4, 0.0, 0.0], [0.0, 0.6, 0.0], [0.4, 0.0, 0.0]]),
}


@dataclass
class Trial:
    participant: str
    condition: str
    task: str
    item: str
    repetition: int
    time_s: float
    mean_error_m: float
    max_error_m: float
    rmse_m: float | None = None
    centroid_error_m: float | None = None
    kept: bool = True
    """Set by :func:`mark_kept`, apart from the store's own choice."""
    drones_m: list[float] = field(default_factory=list)


def traced_m(shape: str, error_m: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The ground truth of ``shape`` (1 m, x-z plane, centre 1 m up) and a smooth trace of it
    that wanders about ``error_m`` from it, both (n, 3)."""
    truth = shape_polyline(TraceShape(shape), 1.0, np.array([0.0, 0.0, 1.0]))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(truth, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], 200)
    dense = np.column_stack([np.interp(u, s, truth[:, k]) for k in range(3)])
    phase = rng.uniform(0, 2 * np.pi, (2, 3))
    wobble = np.sin(np.outer(u, [3.0, 5.0, 7.0]) + phase[:, None, :]).sum(axis=2) / 3.0
    dense[:, 0] += error_m * 1.4 * wobble[0]
    dense[:, 2] += error_m * 1.4 * wobble[1]
    return truth, dense


def build_db(
    path: Path, trials: list[Trial], answers: list[tuple[str, str, str, str, float | None, str | None]],
) -> Path:  # fmt: skip
    """A study database made through the study store's own API (it keeps each group's 3 best)."""
    rng = np.random.default_rng(7)
    with StudyDB(path) as db:
        db.bind_study("known", STUDY_TOML)
        sessions = {}
        for p in sorted({t.participant for t in trials} | {a[0] for a in answers}):
            db.participant(p, simulated=True)
            sessions[p] = db.start_session(p)
        for t in trials:
            record = TrialRecord(
                t.participant, t.condition, TRACING.get(t.condition, "hand"),
                "drawing" if t.task == "tracing" else "formation", "off", t.task, t.item,
                t.repetition, t.time_s, t.max_error_m, t.mean_error_m, t.rmse_m, t.centroid_error_m,
                drone_errors_m=tuple(t.drones_m), streams=_streams(t, rng),
            )  # fmt: skip
            db.add_trial(sessions[t.participant], record, keep_best=3)
        for participant, condition, q, item, value, text in answers:
            db.add_answers(participant, condition, [(q, item, value, text)])
    return path


def _streams(t: Trial, rng: np.random.Generator) -> dict[str, np.ndarray]:
    if t.task == "tracing":
        truth, flown = traced_m(t.item, t.mean_error_m, rng)
        return {"ground_truth": truth, "flown": flown}
    targets = FORMATION_TARGETS_M[t.item]
    angle = rng.uniform(0, 2 * np.pi, 3)
    final = (
        targets + np.column_stack([np.cos(angle), np.sin(angle), np.zeros(3)]) * np.c_[t.drones_m]
    )
    bend = np.sin(np.linspace(0, np.pi, 30))[:, None] * [0.2, 0.0, 0.0]
    track = np.linspace([0.0, -0.8, 0.0], final.mean(axis=0), 30) + bend
    return {"targets": targets, "final": final, "centroid_track": track}


def set_schema_version(path: Path, version: int) -> None:
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA user_version = {version}")
    conn.commit()
    conn.close()


def mark_kept(trials: list[Trial], keep_best: int = 3) -> None:
    """Mark the ``keep_best`` trials of lowest mean error per participant, condition, task, item
    (the contract's rule, computed here apart from the store)."""
    groups: dict[tuple[str, str, str, str], list[Trial]] = {}
    for t in trials:
        groups.setdefault((t.participant, t.condition, t.task, t.item), []).append(t)
    for group in groups.values():
        best = sorted(group, key=lambda t: t.mean_error_m)[:keep_best]
        for t in group:
            t.kept = any(t is b for b in best)


def known_study(
    n_people: int = 4, heavy_tails: bool = False
) -> tuple[list[Trial], list[tuple[str, str, str, str, float | None, str | None]]]:
    """Trials and answers with fixed random numbers: 4 tracing attempts per cell (3 kept)."""
    rng = np.random.default_rng(42)
    trials: list[Trial] = []
    people = [f"P{k + 1}" for k in range(n_people)]
    for p, (cond, inp), (s, shape) in itertools.product(people, TRACING.items(), enumerate(SHAPES)):
        base = (0.05 if inp == "hand" else 0.03) + 0.005 * s
        for rep in range(1, 5):
            noise = rng.normal(0.0, 0.006) + (0.05 if rep == 4 else 0.0)  # the 4th: a bad try
            if heavy_tails and rep == 2 and s == 0:
                noise += 0.25  # one wild attempt a person: far from normal residuals
            mean = abs(base + noise) + 0.001
            trials.append(Trial(p, cond, "tracing", shape, rep, 12.0 + 3 * (inp == "hand") + rng.normal(0, 1),
                                mean, 2.8 * mean, rmse_m=1.3 * mean))  # fmt: skip
    for p, pattern, rep in itertools.product(people, PATTERNS, (1, 2)):
        drones = list(np.abs(rng.normal([0.08, 0.05, 0.09], 0.02)))
        trials.append(Trial(p, "hand-formation", "targeting", pattern, rep, 40 + rng.normal(0, 3),
                            float(np.mean(drones)), max(drones), centroid_error_m=float(abs(rng.normal(0.05, 0.02))),
                            drones_m=drones))  # fmt: skip
    answers = []
    for k, p in enumerate(people):
        for cond in ("hand-drawing", "mouse-drawing", "hand-formation"):
            for item in LIKERT:
                q = "likert" if item == "intuitiveness" else "tlx"
                value = float(1 + (k + LIKERT.index(item) + (cond == "hand-drawing") * 2) % 7)
                answers.append((p, cond, q, item, value, None))
        answers.append(
            (p, "*", "preference", "prefer", None, "hand-drawing" if k % 3 else "mouse-drawing")
        )
        if k < 2:  # the first two also weigh the subscales: P1 picks a pair's first, P2 its second
            for pair in stats.TLX_PAIRS:
                answers.append((p, "hand-drawing", "tlx_pairs", pair, None, pair.split("|")[k]))
    mark_kept(trials)
    return trials, answers


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path], list[Trial]]:
    tmp = tmp_path_factory.mktemp("report")
    trials, answers = known_study()
    db = build_db(tmp / "study.sqlite", trials, answers)
    return tmp / "out", write_report(db, tmp / "out"), trials


def _md_table(text: str, caption: str) -> dict[str, list[str]]:
    """Rows of the Markdown table after ``caption``: first cell -> the other cells."""
    block = text.split(f"**{caption}", 1)[1].split("\n\n", 1)[1]
    rows = {}
    for line in block.splitlines():
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


@pytest.mark.slow  # a whole report: about 10 s
def test_table_i_holds_the_means_of_the_kept_trials(
    report: tuple[Path, list[Path], list[Trial]],
) -> None:
    out, _, trials = report
    rows = _md_table((out / "table1.md").read_text(), "Tracing")
    assert rows[""] == [f"{s.capitalize()} {i}" for s in SHAPES for i in ("H", "M")]
    for name, attr in (("Max error, m", "max_error_m"), ("Mean error, m", "mean_error_m"),
                       ("RMSE, m", "rmse_m"), ("Time, s", "time_s")):  # fmt: skip
        expected = [
            np.mean([getattr(t, attr) for t in trials if t.kept and t.item == s and t.condition == c])
            for s in SHAPES for c in TRACING
        ]  # fmt: skip
        assert [float(v) for v in rows[name]] == pytest.approx(expected, abs=0.005 + 1e-9)


@pytest.mark.slow  # a whole report: about 10 s
def test_table_ii_holds_drone_formation_and_centroid_errors_in_cm(
    report: tuple[Path, list[Path], list[Trial]],
) -> None:
    out, _, trials = report
    rows = _md_table((out / "table2.md").read_text(), "Targeting")
    for k, pattern in enumerate(PATTERNS):
        mine = [t for t in trials if t.task == "targeting" and t.item == pattern]
        for d in range(3):
            assert float(rows[f"Drone {d + 1} mean error, cm"][k]) == pytest.approx(
                100 * np.mean([t.drones_m[d] for t in mine]), abs=0.051
            )
        assert float(rows["Formation mean error, cm"][k]) == pytest.approx(
            100 * np.mean([t.mean_error_m for t in mine]), abs=0.051
        )
        centroid = [t.centroid_error_m for t in mine]
        assert float(rows["Mean formation centroid error, cm"][k]) == pytest.approx(
            100 * np.mean(centroid), abs=0.051
        )
        assert float(rows["Max formation centroid error, cm"][k]) == pytest.approx(
            100 * np.max(centroid), abs=0.051
        )
        assert float(rows["Time, s"][k]) == pytest.approx(
            np.mean([t.time_s for t in mine]), abs=0.051
        )


@pytest.mark.slow  # a whole report: about 10 s
def test_the_latex_tables_have_the_paper_layout(
    report: tuple[Path, list[Path], list[Trial]],
) -> None:
    out, _, _ = report
    tex = (out / "table1.tex").read_text()
    assert "\\multicolumn{2}{c|}{Square}" in tex
    assert tex.count("\\multicolumn{1}{c|}{H}") == 3
    assert "Mean error, m &" in tex
    assert "\\label{tab:error}" in tex
    assert "Target pattern" in (out / "table2.tex").read_text()


@pytest.mark.slow  # a whole report: about 10 s
def test_the_one_way_anova_matches_scipy(report: tuple[Path, list[Path], list[Trial]]) -> None:
    out, _, trials = report
    text = (out / "statistics.md").read_text()
    for cond in TRACING:
        groups = [
            [t.mean_error_m for t in trials if t.kept and t.condition == cond and t.item == s]
            for s in SHAPES
        ]
        f, p = scipy.stats.f_oneway(*groups)
        line = next(x for x in text.splitlines() if f"tracing mean error by item ({cond})" in x)
        assert "one-way ANOVA" in line
        assert f"F(2, 33) = {f:.3g}" in line
        assert _p_of(line) == pytest.approx(p, abs=0.001)


def _p_of(line: str) -> float:
    """The p of the test (not of the normality check) in a statistics line; 0 for p < 0.001."""
    match = re.search(r"= [-0-9.e+]+, p ([=<]) ([0-9.]+)", line)
    assert match, line
    return 0.0 if match.group(1) == "<" else float(match.group(2))


@pytest.mark.slow  # a whole report: about 10 s
def test_repeated_measures_anova_over_input_and_its_effect_size(
    report: tuple[Path, list[Path], list[Trial]],
) -> None:
    out, _, trials = report
    line = next(x for x in (out / "statistics.md").read_text().splitlines()
                if "tracing time by condition (all items)" in x)  # fmt: skip
    people = sorted({t.participant for t in trials})
    means = np.array([[np.mean([t.time_s for t in trials if t.kept and t.task == "tracing" and t.participant == p and t.condition == c])
                       for c in TRACING] for p in people])  # fmt: skip
    t_stat, p_value = scipy.stats.ttest_rel(means[:, 0], means[:, 1])
    assert "repeated-measures ANOVA" in line
    assert f"F(1, 3) = {t_stat**2:.3g}" in line
    assert _p_of(line) == pytest.approx(p_value, abs=0.001)
    eta = float(re.search(r"partial η² = ([0-9.]+)", line).group(1))  # type: ignore[union-attr]
    assert eta == pytest.approx(t_stat**2 / (t_stat**2 + 3), abs=0.001)


@pytest.mark.slow  # a whole report: about 10 s
def test_heavy_tailed_errors_get_the_rank_test_and_the_reason(tmp_path: Path) -> None:
    trials, answers = known_study(n_people=6, heavy_tails=True)
    write_report(
        build_db(tmp_path / "s.sqlite", trials, answers), tmp_path / "out", with_figures=False
    )
    text = (tmp_path / "out" / "statistics.md").read_text()
    line = next(x for x in text.splitlines() if "tracing mean error by item (hand-drawing)" in x)
    groups = [
        [t.mean_error_m for t in trials if t.kept and t.condition == "hand-drawing" and t.item == s]
        for s in SHAPES
    ]
    assert (
        scipy.stats.shapiro(np.concatenate([np.subtract(g, np.mean(g)) for g in groups])).pvalue
        < 0.05
    )
    h, p = scipy.stats.kruskal(*groups)
    assert "Kruskal-Wallis H" in line
    assert "fail Shapiro-Wilk" in line
    assert f"H(2) = {h:.3g}" in line
    assert _p_of(line) == pytest.approx(p, abs=0.001)


@pytest.mark.slow  # a whole report: about 10 s
def test_likert_answers_get_the_signed_rank_test_and_the_chi_squares(
    report: tuple[Path, list[Path], list[Trial]],
) -> None:
    out, _, _ = report
    text = (out / "statistics.md").read_text()
    line = next(x for x in text.splitlines() if "likert intuitiveness by condition (tracing)" in x)
    assert "Wilcoxon signed-rank" in line
    assert "ordinal" in line
    assert "chi-square goodness of fit" in text
    assert "| mental vs physical (hand-drawing) |" in text


@pytest.mark.slow  # a whole report: about 10 s
def test_one_participant_says_what_it_cannot_compute(tmp_path: Path) -> None:
    trials, answers = known_study(n_people=1)
    paths = write_report(build_db(tmp_path / "one.sqlite", trials, answers), tmp_path / "out")
    text = (tmp_path / "out" / "statistics.md").read_text()
    assert "needs ≥ 2 participants" in text
    assert "one participant (P1) with data" in text
    assert "F(" not in text
    assert "H(" not in text
    assert {p.name for p in paths} >= {"table1.md", "table2.md", "report.md", "statistics.md"}


def test_a_wrong_schema_version_is_one_clear_line(tmp_path: Path) -> None:
    trials, answers = known_study(n_people=1)
    db = build_db(tmp_path / "v2.sqlite", trials, answers)
    set_schema_version(db, 2)
    with pytest.raises(
        InputDataError, match=r"schema version 2, this SwarmPaint reads version 1"
    ) as err:
        write_report(db, tmp_path / "out")
    assert "\n" not in str(err.value)
    not_sqlite = tmp_path / "text.sqlite"
    not_sqlite.write_text("hello, not a database\n" * 50)
    with pytest.raises(InputDataError, match="not a readable study database"):
        read_study(not_sqlite)


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (
            "UPDATE trial SET time_s = 'fast' WHERE id = 1",
            "trial row 1: time_s = 'fast', expected a time",
        ),
        (
            "UPDATE trial SET time_s = -5 WHERE id = 2",
            "trial row 2: time_s = -5.0, expected a time",
        ),
        ("UPDATE trial SET time_s = 9e999 WHERE id = 1", "time_s = inf"),
        (
            "UPDATE trial SET mean_error_m = -1 WHERE id = 3",
            "mean_error_m = -1.0, expected an error",
        ),
        ("UPDATE trial SET repetition = 'x' WHERE id = 1", "repetition = 'x'"),
        ("UPDATE trial SET kept = 2 WHERE id = 1", "kept = 2, expected 0 or 1"),
        (
            "UPDATE trial_drone SET error_m = 'x' WHERE rowid = 1",
            "trial_drone row 1: error_m = 'x'",
        ),
        (
            "UPDATE trial_stream SET points = 'text' WHERE rowid = 1",
            "points = 'text', expected a blob",
        ),
        (
            "UPDATE answer SET value = 1e300 WHERE rowid = 1",
            "answer row 1: value = 1e+300, expected a rating",
        ),
        ("UPDATE answer SET value = 'seven' WHERE rowid = 1", "value = 'seven'"),
    ],
)
def test_a_hand_edited_value_is_named_not_averaged_into_the_report(
    tmp_path: Path, edit: str, needle: str
) -> None:
    trials, answers = known_study(n_people=1)
    db = build_db(tmp_path / "edited.sqlite", trials, answers)
    with sqlite3.connect(db) as conn:
        conn.execute(edit)
    conn.close()
    with pytest.raises(InputDataError, match=re.escape(needle)) as err:
        read_study(db)
    assert str(err.value).startswith(f"study database {db}: ")
    assert "was the file edited?" in str(err.value)


@pytest.mark.slow  # a whole report: about 10 s
def test_the_figures_exist_as_png_and_svg(report: tuple[Path, list[Path], list[Trial]]) -> None:
    out, paths, _ = report
    names = {p.name for p in paths if p.parent.name == "figures"}
    for stem in (
        "tracing_paths",
        "targeting_line",
        "targeting_triangle",
        "errors_tracing",
        "errors_targeting",
        "likert",
    ):
        assert {f"{stem}.png", f"{stem}.svg"} <= names
    for p in paths:
        assert p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        if p.suffix == ".svg":
            assert "<svg" in p.read_text()[:1000]
    assert "![" in (out / "report.md").read_text()


@pytest.mark.slow  # a whole report: about 10 s
def test_the_report_gives_the_overall_errors_beside_the_papers(
    report: tuple[Path, list[Path], list[Trial]],
) -> None:
    out, _, trials = report
    text = (out / "report.md").read_text()
    kept = [t for t in trials if t.kept and t.condition == "hand-drawing"]
    people = sorted({t.participant for t in kept})
    per_person = [np.mean([t.mean_error_m for t in kept if t.participant == p]) for p in people]
    low, high = scipy.stats.t.interval(
        0.95, len(people) - 1, np.mean(per_person), scipy.stats.sem(per_person)
    )
    mean = np.mean([t.mean_error_m for t in kept])
    assert (
        f"- tracing, hand-drawing: mean error {mean * 100:.1f} cm (95 % CI {low * 100:.1f} to "
        f"{high * 100:.1f} cm) over {len(kept)} kept trials of 4 participants; the paper: 5.6 cm"
    ) in text
    assert "For reference, the paper's Table I beside ours" in text


@pytest.mark.slow  # a whole report: about 10 s
def test_raw_and_weighted_tlx_per_condition(report: tuple[Path, list[Path], list[Trial]]) -> None:
    out, _, _ = report
    _, answers = known_study()
    rated = {(a[0], a[1], a[3]): a[4] for a in answers if a[2] == "tlx"}
    weights = {"P1": [5, 4, 3, 2, 1, 0], "P2": [0, 1, 2, 3, 4, 5]}  # first / second of each pair
    text = (out / "questionnaires.md").read_text()
    for cond in ("hand-drawing", "mouse-drawing"):
        raw = [
            np.mean([rated[(p, cond, s)] for s in stats.TLX_SUBSCALES])
            for p in ("P1", "P2", "P3", "P4")
        ]
        row = next(x for x in text.splitlines() if x.startswith(f"| {cond} | raw TLX |"))
        assert row.split("|")[3:6] == [" 4 ", " 4 ", f" {np.mean(raw):.2f} "]
        weighted = [
            np.dot([rated[(p, cond, s)] for s in stats.TLX_SUBSCALES], weights[p]) / 15 for p in ("P1", "P2")
        ]  # fmt: skip
        row = next(x for x in text.splitlines() if x.startswith(f"| {cond} | weighted TLX |"))
        assert row.split("|")[3:6] == [" 2 ", " 2 ", f" {np.mean(weighted):.2f} "]
    assert "no weighted TLX for P3" not in text


def test_shape_assist_conditions_are_their_own_column_group() -> None:
    conditions = (
        stats.Condition("hand-drawing", "hand", "drawing"),
        stats.Condition("hand-assisted", "hand", "drawing", "automatic"),
        stats.Condition("mouse-drawing", "mouse", "drawing"),
    )
    trials = tuple(
        stats.TrialRecord(k, p, c.id, c.input, "drawing", c.shape_assist, "tracing", item, 1,
                          10.0 + k, 0.1, 0.01 * (k % 7 + 1), 0.05, None, True, True)
        for k, (p, c, item) in enumerate(itertools.product(("P1", "P2"), conditions, ("square", "circle")))
    )  # fmt: skip
    study = stats.StudyData("assist", "likert7", conditions, ("P1", "P2"), trials, ())
    table = table_i(study, stats.analyze(study))
    assert table.columns[:2] == [
        ("shape assist off", "Square", "H"),
        ("shape assist off", "Square", "M"),
    ]
    assert ("shape assist automatic", "Circle", "H") in table.columns
    mean_row = dict(table.rows)["Mean error, m"]
    square_assisted = table.columns.index(("shape assist automatic", "Square", "H"))
    assert float(mean_row[square_assisted]) == pytest.approx(
        np.mean(
            [t.mean_error_m for t in trials if t.shape_assist == "automatic" and t.item == "square"]
        ),
        abs=0.005,
    )  # type: ignore[misc]
    assert "\\multicolumn{4}{c|}{shape assist off}" in table.latex()
    assert "| shape assist automatic Square H |" in table.markdown()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=30))
def test_the_confidence_interval_contains_the_mean(values: list[float]) -> None:
    ci = stats.mean_ci(values)
    assert ci is not None
    mean = float(np.mean(values))
    slack = 1e-9 * max(1.0, abs(mean))
    assert ci[0] <= mean + slack
    assert mean - slack <= ci[1]


@settings(deadline=None)
@given(st.lists(st.integers(0, 100), min_size=6, max_size=6), st.floats(0.5, 10.0))
def test_weighted_tlx_equals_raw_tlx_when_all_weights_are_equal(
    ratings: list[int], weight: float
) -> None:
    named = dict(zip(stats.TLX_SUBSCALES, map(float, ratings), strict=True))
    equal = dict.fromkeys(stats.TLX_SUBSCALES, weight)
    assert stats.weighted_tlx(named, equal) == pytest.approx(stats.raw_tlx(named))


def test_tlx_weights_count_the_chosen_subscales() -> None:
    choices = {pair: pair.split("|")[0] for pair in stats.TLX_PAIRS}
    weights = stats.tlx_weights(choices)
    assert weights == {
        "mental": 5,
        "physical": 4,
        "temporal": 3,
        "performance": 2,
        "effort": 1,
        "frustration": 0,
    }
    ratings = dict(zip(stats.TLX_SUBSCALES, [6.0, 5, 4, 3, 2, 1], strict=True))
    assert stats.weighted_tlx(ratings, weights) == pytest.approx((30 + 20 + 12 + 6 + 2) / 15)


def test_figures_of_a_study_without_streams_on_the_nasa_scale(tmp_path: Path) -> None:
    trials = tuple(
        stats.TrialRecord(k, f"P{k % 2}", "hand-drawing", "hand", "drawing", "off", "tracing",
                          "star", 1 + k // 2, 9.0, 0.2, 0.05 + 0.01 * k, 0.07, None, True, True)
        for k in range(4)
    )  # fmt: skip
    answers = tuple(
        stats.AnswerRecord(f"P{k}", "hand-drawing", "tlx", s, float(v), None)
        for k in range(2)
        for s, v in zip(stats.TLX_SUBSCALES, (0, 15, 50, 85, 100, 100), strict=True)
    )
    study = stats.StudyData("nasa", "nasa", (stats.Condition("hand-drawing", "hand", "drawing"),),
                            ("P0", "P1"), trials, answers)  # fmt: skip
    paths = figures.write_figures(study, tmp_path / "figures")
    assert {p.name for p in paths} == {
        f"{stem}.{ext}" for stem in ("tracing_paths", "errors_tracing", "likert") for ext in ("png", "svg")
    }  # fmt: skip
    assert figures._levels("tlx", [0, 14, 15, 50, 85, 100], "nasa").tolist() == [1, 1, 2, 4, 6, 7]
    assert figures._levels("likert", [1, 4, 7], "nasa").tolist() == [1, 4, 7]


def test_sigterm_while_the_report_is_written_stops_it_as_ctrl_c_does(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """SIGTERM after the run loop killed the process silently (exit 143) and left hidden
    temporary files; it now ends as Ctrl-C does, in one line, with status 130."""
    import os
    import signal

    from swarmpaint import files
    from swarmpaint.app.cli import main
    from swarmpaint.study import report as report_module

    trials, answers = known_study()
    db = build_db(tmp_path / "study.sqlite", trials, answers)
    written: list[str] = []

    def write_then_terminated(path: Path, text: str, what: str) -> Path:
        done = files.write_text(path, text, what)
        written.append(done.name)
        os.kill(os.getpid(), signal.SIGTERM)  # a service manager's stop, mid-report
        return done

    monkeypatch.setattr(report_module, "write_text", write_then_terminated)
    out = tmp_path / "out"
    assert main(["study", "report", str(db), "--out", str(out)]) == 130
    assert capsys.readouterr().err == "swarmpaint study: interrupted by SIGTERM\n"
    assert len(written) == 1
    assert [p.name for p in out.rglob(".*")] == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_table_of_one_column_names_it() -> None:
    """With one column no header level varies, and the Markdown header came out empty."""
    from swarmpaint.study.report import Table

    one = Table("T", "t", [("Square", "M", "suggest")], [("Mean error, cm", ["3.1"])])
    assert one.markdown().splitlines()[2] == "|  | Square M suggest |"
    two = Table("T", "t", [("Square", "M"), ("Square", "H")], [("x", ["1", "2"])])
    assert two.markdown().splitlines()[2] == "|  | M | H |"
