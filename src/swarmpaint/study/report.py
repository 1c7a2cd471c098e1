"""The report of a user study: the paper's Table I and Table II, the statistics and the figures.

:func:`write_report` reads a study database (read only; schema version 1, the store that
``swarmpaint study run`` fills) and writes, through :mod:`swarmpaint.files`:

* ``table1.md`` / ``table1.tex``: Table I of the paper (tracing: max error, mean error, RMSE and
  time per pattern and input, H = hand, M = mouse), generalised to the study's items and
  conditions; a condition with shape assist on is its own column group;
* ``table2.md`` / ``table2.tex``: Table II (targeting: each drone's mean error, the formation mean
  error, mean and max centroid error, time per target pattern) in cm;
* ``statistics.md``: every summary and test of :mod:`swarmpaint.study.stats`, which test ran and
  why, and what could not be computed;
* ``questionnaires.md``: medians and means of every questionnaire item, raw (and weighted) TLX;
* ``report.md``: all of it with the figures (:mod:`swarmpaint.study.figures`) and, for
  reference, the paper's own Table I and II numbers beside ours.

The numbers are the means over the kept trials (``trial.kept``; the paper kept each participant's
three best attempts), as in the paper's tables.
"""

from __future__ import annotations

import sqlite3
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from swarmpaint.errors import InputDataError
from swarmpaint.files import check_input_file, check_output_dir, write_text
from swarmpaint.study import figures
from swarmpaint.study.stats import (
    ALL_ITEMS,
    Analysis,
    AnswerRecord,
    Condition,
    StatResult,
    StudyData,
    Summary,
    TrialRecord,
    analyze,
    metric_label,
)

SCHEMA_VERSION = 1
"""The study database schema this report reads (``PRAGMA user_version``)."""
STREAM_KINDS = ("ground_truth", "processed", "flown", "targets", "final", "centroid_track")
"""The trial streams the figures draw."""
INPUT_LETTERS = {"hand": "H", "mouse": "M"}

TABLE_I_ROWS = (
    ("Max error, m", "max_error_m"),
    ("Mean error, m", "mean_error_m"),
    ("RMSE, m", "rmse_m"),
    ("Time, s", "time_s"),
)
PAPER_TABLE_I: dict[tuple[str, str], tuple[float, float, float, float]] = {
    ("square", "hand"): (0.19, 0.06, 0.08, 15.50),
    ("square", "mouse"): (0.11, 0.04, 0.05, 5.52),
    ("circle", "hand"): (0.17, 0.06, 0.08, 13.47),
    ("circle", "mouse"): (0.08, 0.03, 0.04, 4.89),
    ("triangle", "hand"): (0.13, 0.04, 0.05, 12.04),
    ("triangle", "mouse"): (0.06, 0.02, 0.03, 4.50),
}
"""The paper's Table I: (item, input) -> max error, mean error, RMSE [m], time [s]."""
PAPER_TABLE_II: dict[str, dict[str, float]] = {
    "line": {"drone 1": 8.9, "drone 2": 4.5, "drone 3": 8.5, "formation": 7.3,
             "centroid mean": 4.3, "centroid max": 11.3, "time": 41.0},
    "triangle": {"drone 1": 8.9, "drone 2": 10.1, "drone 3": 8.6, "formation": 7.8,
                 "centroid mean": 5.2, "centroid max": 8.8, "time": 44.0},
}  # fmt: skip
"""The paper's Table II, by target pattern: errors [cm], time [s]."""
PAPER_OVERALL = {
    ("tracing", "mean_error_m", "hand"): "5.6 cm (95 % CI 4.6 to 6.6 cm) by hand",
    ("tracing", "mean_error_m", "mouse"): "3.1 cm (95 % CI 2.7 to 3.5 cm) by mouse",
    ("targeting", "centroid_error_m", "hand"): "4.74 cm (95 % CI 2.91 to 6.56 cm)",
}
"""The paper's overall mean errors (IV.A and IV.B), by task, metric and input."""
DASH = "–"


def write_report(db_path: Path, out_dir: Path, *, with_figures: bool = True) -> list[Path]:
    """Read the study database ``db_path`` and write the report files into ``out_dir``.

    Returns every path written (tables, statistics, questionnaire summary, report and, unless
    ``with_figures`` is False, the figures in ``out_dir/figures``). Raises
    :class:`InputDataError` for a file that is not a version-1 study database.
    """
    study = read_study(db_path)
    out = check_output_dir(out_dir, "report folder")
    analysis = analyze(study)
    figure_paths = figures.write_figures(study, out / "figures") if with_figures else []
    table1, table2 = table_i(study, analysis), table_ii(study, analysis)
    texts = {
        "table1.md": table1.markdown(),
        "table1.tex": table1.latex(),
        "table2.md": table2.markdown(),
        "table2.tex": table2.latex(),
        "statistics.md": statistics_markdown(study, analysis),
        "questionnaires.md": questionnaires_markdown(study, analysis),
    }
    texts["report.md"] = report_markdown(study, analysis, texts, figure_paths, out)
    written = [write_text(out / name, text, "report file") for name, text in texts.items()]
    return written + figure_paths


def read_study(db_path: Path) -> StudyData:
    """The kept trials, answers and streams of the study database ``db_path`` (opened read only)."""
    path = check_input_file(db_path, "study database")
    try:
        conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
    except sqlite3.Error as exc:
        raise InputDataError(f"cannot open study database {path}: {exc}") from None
    try:
        return _read(conn, path)
    except sqlite3.Error as exc:
        raise InputDataError(
            f"{path} is not a readable study database ({exc}): give the file written by "
            "swarmpaint study run"
        ) from None
    finally:
        conn.close()


def _read(conn: sqlite3.Connection, path: Path) -> StudyData:
    version = int(conn.execute("PRAGMA user_version").fetchone()[0])
    if version != SCHEMA_VERSION:
        raise InputDataError(
            f"study database {path} has schema version {version}, this SwarmPaint reads version "
            f"{SCHEMA_VERSION}: give a database written by swarmpaint study run of this version"
        )
    _check_values(conn, path)
    meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
    trials = _trials(conn)
    answers = tuple(
        AnswerRecord(*row)
        for row in conn.execute(
            "SELECT participant_id, condition, questionnaire, item, value, text FROM answer "
            "ORDER BY participant_id, condition, questionnaire, item"
        )
    )
    participants = tuple(
        r[0] for r in conn.execute("SELECT id FROM participant ORDER BY order_index, id")
    )
    settings = _study_settings(meta.get("study_toml", ""), trials)
    simulated = tuple(r[0] for r in conn.execute("SELECT id FROM participant WHERE simulated = 1"))
    return StudyData(
        name=meta.get("name", path.stem),
        scale=settings.scale,
        conditions=settings.conditions,
        participants=participants,
        trials=trials,
        answers=answers,
        n_trials_stored=int(conn.execute("SELECT COUNT(*) FROM trial").fetchone()[0]),
        streams=_streams(conn, path),
        item_order=settings.item_order,
        simulated=simulated,
    )


_NUMBER = "typeof({c}) NOT IN ('integer', 'real')"
_VALUE_CHECKS = (
    ("trial", "time_s", f"{_NUMBER} OR {{c}} < 0 OR {{c}} > 1e7", "a time of 0 s or more"),
    *(
        (
            "trial",
            c,
            f"{{c}} IS NOT NULL AND ({_NUMBER} OR {{c}} < 0 OR {{c}} > 1e6)",
            "an error of 0 m or more",
        )
        for c in ("max_error_m", "mean_error_m", "rmse_m", "centroid_error_m")
    ),
    (
        "trial",
        "repetition",
        "typeof({c}) != 'integer' OR {c} < 1",
        "a repetition number of 1 or more",
    ),
    ("trial", "completed", "{c} NOT IN (0, 1)", "0 or 1"),
    ("trial", "kept", "{c} NOT IN (0, 1)", "0 or 1"),
    ("trial_drone", "error_m", f"{_NUMBER} OR {{c}} < 0 OR {{c}} > 1e6", "an error of 0 m or more"),
    ("trial_drone", "drone", "typeof({c}) != 'integer' OR {c} < 0", "a drone index"),
    ("trial_stream", "points", "typeof({c}) != 'blob'", "a blob of float64 rows"),
    (
        "answer",
        "value",
        f"{{c}} IS NOT NULL AND ({_NUMBER} OR {{c}} < 0 OR {{c}} > 100)",
        "a rating of 0 to 100",
    ),
)
"""(table, column, SQL condition of a bad value, what a good one is): every value SwarmPaint
writes passes; a hand-edited one that fails is named rather than averaged into the report."""


def _check_values(conn: sqlite3.Connection, path: Path) -> None:
    for table, column, bad, good in _VALUE_CHECKS:
        row = conn.execute(
            f"SELECT rowid, {column} FROM {table} WHERE {bad.format(c=column)} LIMIT 1"
        ).fetchone()
        if row is not None:
            shown = f"{len(row[1])} bytes" if isinstance(row[1], bytes) else repr(row[1])[:40]
            raise InputDataError(
                f"study database {path}: {table} row {row[0]}: {column} = {shown}, expected "
                f"{good}; SwarmPaint does not write that: was the file edited? restore it or "
                "mend that row"
            )


def _trials(conn: sqlite3.Connection) -> tuple[TrialRecord, ...]:
    drones: dict[int, list[tuple[int, float]]] = {}
    for trial_id, drone, error_m in conn.execute(
        "SELECT trial_id, drone, error_m FROM trial_drone ORDER BY trial_id, drone"
    ):
        drones.setdefault(int(trial_id), []).append((int(drone), float(error_m)))
    rows = conn.execute(
        "SELECT id, participant_id, condition, input, control_mode, shape_assist, task, item, "
        "repetition, time_s, max_error_m, mean_error_m, rmse_m, centroid_error_m, completed, kept "
        "FROM trial WHERE kept = 1 ORDER BY participant_id, condition, task, item, repetition, id"
    ).fetchall()
    return tuple(_trial(row, tuple(drones.get(int(row[0]), ()))) for row in rows)


def _trial(row: Sequence[Any], drones: tuple[tuple[int, float], ...]) -> TrialRecord:
    """A trial row (the columns of :func:`_trials`' query, in order) as a record."""
    (trial_id, person, condition, inp, mode, assist, task, item, repetition, time_s,
     max_m, mean_m, rmse_m, centroid_m, completed, kept) = row  # fmt: skip
    return TrialRecord(
        int(trial_id), str(person), str(condition), str(inp), str(mode), str(assist), str(task),
        str(item), int(repetition), float(time_s), max_m, mean_m, rmse_m, centroid_m,
        completed=bool(completed), kept=bool(kept), drone_errors_m=drones,
    )  # fmt: skip


def _streams(conn: sqlite3.Connection, path: Path) -> dict[tuple[int, str], Any]:
    marks = ", ".join("?" for _ in STREAM_KINDS)
    streams = {}
    for trial_id, kind, blob in conn.execute(
        f"SELECT s.trial_id, s.kind, s.points FROM trial_stream s JOIN trial t "
        f"ON t.id = s.trial_id WHERE t.kept = 1 AND s.kind IN ({marks})",
        STREAM_KINDS,
    ):
        data = bytes(blob)
        if len(data) % 32:
            raise InputDataError(
                f"study database {path}: stream {kind} of trial {trial_id} is {len(data)} bytes, "
                "not rows of 4 float64 (t_s, x_m, y_m, z_m)"
            )
        streams[(int(trial_id), str(kind))] = np.frombuffer(data, dtype="<f8").reshape(-1, 4)
    return streams


@dataclass(frozen=True)
class _Settings:
    conditions: tuple[Condition, ...]
    scale: str
    item_order: dict[str, tuple[str, ...]]


def _study_settings(toml_text: str, trials: Sequence[TrialRecord]) -> _Settings:
    """The conditions and items in the study file's order, and the questionnaire scale.

    Read leniently from the stored study file: the report must work on any database, so a
    missing or odd study file falls back to the conditions seen in the trials and "likert7".
    """
    try:
        data = tomllib.loads(toml_text)
    except tomllib.TOMLDecodeError:
        data = {}
    conditions = []
    for table in _tables(data, "conditions"):
        if isinstance(table.get("id"), str):
            conditions.append(Condition(
                table["id"], str(table.get("input", "hand")),
                str(table.get("control_mode", "drawing")), str(table.get("shape_assist", "off")),
            ))  # fmt: skip
    known = {c.id for c in conditions}
    for t in trials:
        if t.condition not in known:
            conditions.append(Condition(t.condition, t.input, t.control_mode, t.shape_assist))
            known.add(t.condition)
    order: dict[str, list[str]] = {}
    for task in _tables(data, "tasks"):
        items = task.get("items", [])
        names = (
            [_item_name(i) for i in items if isinstance(i, str)] if isinstance(items, list) else []
        )
        order.setdefault(str(task.get("kind", "")), []).extend(names)
    questionnaire = data.get("questionnaire", {})
    scale = questionnaire.get("scale", "likert7") if isinstance(questionnaire, dict) else "likert7"
    return _Settings(
        tuple(conditions), scale if scale in ("likert7", "nasa") else "likert7",
        {k: tuple(dict.fromkeys(v)) for k, v in order.items()},
    )  # fmt: skip


def _tables(data: dict[str, Any], key: str) -> list[dict[str, Any]]:
    value = data.get(key, [])
    return [v for v in value if isinstance(v, dict)] if isinstance(value, list) else []


def _item_name(item: str) -> str:
    """The name trials store for a study file's item: a path file's stem, else the item."""
    return PurePath(item).stem if item.lower().endswith(".csv") else item


class Table:
    """A table with grouped column headers, rendered as Markdown or as LaTeX (paper style).

    ``columns[j]`` is the header path of column j from the top level down, e.g.
    ``("Square", "H")``; consecutive equal prefixes become one LaTeX ``\\multicolumn``.
    """

    def __init__(
        self, caption: str, label: str, columns: Sequence[tuple[str, ...]],
        rows: Sequence[tuple[str, Sequence[str]]],
    ) -> None:  # fmt: skip
        self.caption = caption
        self.label = label
        self.columns = [tuple(c) for c in columns]
        self.rows = [(name, list(cells)) for name, cells in rows]

    def markdown(self) -> str:
        """A Markdown table; a column's header joins its header path (less levels all share,
        unless there is only one column)."""
        if not self.columns:
            return f"**{self.caption}**: no kept trials.\n"
        depth = max((len(c) for c in self.columns), default=0)
        varying = [k for k in range(depth) if len({c[k : k + 1] for c in self.columns}) > 1]
        varying = varying or list(range(depth))  # one column: nothing varies, name it whole
        head = ["", *(" ".join(c[k] for k in varying if k < len(c)) for c in self.columns)]
        lines = [f"**{self.caption}**", "", _md_row(head), _md_row(["---"] * len(head))]
        lines += [_md_row([name, *cells]) for name, cells in self.rows]
        return "\n".join(lines) + "\n"

    def latex(self) -> str:
        """A LaTeX ``table`` with one header row per header level, as the paper's tables."""
        if not self.columns:
            return f"% {self.caption}: no kept trials.\n"
        n = len(self.columns)
        lines = [
            "\\begin{table}[htbp]", f"\\caption{{{_tex(self.caption)}}}", "\\centering",
            f"\\begin{{tabular}}{{|l|{'c' * n}|}}", "\\hline",
        ]  # fmt: skip
        depth = max((len(c) for c in self.columns), default=0)
        for level in range(depth):
            cells = []
            for text, span in _spans([c[: level + 1] for c in self.columns]):
                cells.append(f"\\multicolumn{{{span}}}{{c|}}{{{_tex(text)}}}")
            rule = "\\hline" if level == depth - 1 else f"\\cline{{2-{n + 1}}}"
            lines.append(" & " + " & ".join(cells) + f" \\\\ {rule}")
        for name, row in self.rows:
            lines.append(_tex(name) + " & " + " & ".join(_tex(c) for c in row) + " \\\\ \\hline")
        lines += ["\\end{tabular}", f"\\label{{{self.label}}}", "\\end{table}"]
        return "\n".join(lines) + "\n"


def _spans(paths: Sequence[tuple[str, ...]]) -> list[tuple[str, int]]:
    """Runs of equal header paths: (label of the last level, run length)."""
    runs: list[tuple[tuple[str, ...], int]] = []
    for path in paths:
        if runs and runs[-1][0] == path:
            runs[-1] = (path, runs[-1][1] + 1)
        else:
            runs.append((path, 1))
    return [(path[-1] if path else "", span) for path, span in runs]


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


_TEX_SPECIAL = {
    "\\": "\\textbackslash{}", "&": "\\&", "%": "\\%", "$": "\\$", "#": "\\#", "_": "\\_",
    "{": "\\{", "}": "\\}", "~": "\\textasciitilde{}", "^": "\\textasciicircum{}",
}  # fmt: skip


def _tex(text: str) -> str:
    return "".join(_TEX_SPECIAL.get(ch, ch) for ch in text)


def condition_label(
    study: StudyData, condition_id: str, task: str, *, show_assist: bool = True
) -> str:
    """H or M for a condition (the paper's letters), with its shape assist when on and shown.

    Falls back to the condition id where two conditions of the task would get the same label
    (among those with the same shape assist when it is not shown: a table's column group).
    """
    assist = study.condition(condition_id).shape_assist

    def short(cid: str) -> str:
        cond = study.condition(cid)
        letter = INPUT_LETTERS.get(cond.input, cond.input)
        hidden = cond.shape_assist == "off" or not show_assist
        return letter if hidden else f"{letter} {cond.shape_assist}"

    peers = [
        c for c in study.task_conditions(task)
        if show_assist or study.condition(c).shape_assist == assist
    ]  # fmt: skip
    mine = short(condition_id)
    return mine if [short(c) for c in peers].count(mine) <= 1 else condition_id


def _assist_groups(study: StudyData, task: str) -> list[tuple[str, list[str]]]:
    """The task's conditions grouped by shape assist, "off" first."""
    groups: dict[str, list[str]] = {}
    for c in study.task_conditions(task):
        groups.setdefault(study.condition(c).shape_assist, []).append(c)
    order = sorted(groups, key=lambda a: (a != "off", a))
    return [(a, groups[a]) for a in order]


def _fmt(value: float | None, digits: int, scale: float = 1.0) -> str:
    return DASH if value is None else f"{value * scale:.{digits}f}"


def table_i(study: StudyData, analysis: Analysis) -> Table:
    """Table I: tracing errors [m] and time [s] per item and condition (kept trials' means)."""
    columns: list[tuple[str, ...]] = []
    keys: list[tuple[str, str]] = []
    groups = _assist_groups(study, "tracing")
    for assist, conds in groups:
        for item in study.items("tracing"):
            for c in conds:
                label = condition_label(study, c, "tracing", show_assist=len(groups) == 1)
                head = (item.capitalize(), label)
                columns.append(head if len(groups) == 1 else (f"shape assist {assist}", *head))
                keys.append((item, c))
    rows = []
    for name, metric in TABLE_I_ROWS:
        cells = []
        for item, c in keys:
            s = analysis.cell("tracing", item, c, metric)
            cells.append(_fmt(None if s is None else s.mean, 2))
        rows.append((name, cells))
    return Table(
        "Tracing: trajectories drawn by the hand (H) and the mouse (M), mean of the kept trials",
        "tab:error", columns, rows,
    )  # fmt: skip


def _table_ii_rows(study: StudyData) -> list[tuple[str, str, Callable[[Summary], float], float]]:
    """(row name, metric, statistic of the summary, unit factor) of Table II."""

    def mean(s: Summary) -> float:
        return s.mean

    def maximum(s: Summary) -> float:
        return s.maximum

    rows = [
        (f"Drone {d + 1} mean error, cm", f"drone_{d}_error_m", mean, 100.0) for d in study.drones()
    ]
    return [
        *rows,
        ("Formation mean error, cm", "mean_error_m", mean, 100.0),
        ("Mean formation centroid error, cm", "centroid_error_m", mean, 100.0),
        ("Max formation centroid error, cm", "centroid_error_m", maximum, 100.0),
        ("Time, s", "time_s", mean, 1.0),
    ]


def table_ii(study: StudyData, analysis: Analysis) -> Table:
    """Table II: targeting errors [cm] and time [s] per target pattern (and condition)."""
    conds = study.task_conditions("targeting")
    keys = [(item, c) for c in conds for item in study.items("targeting")]
    columns = [
        ("Target pattern", item.capitalize())
        if len(conds) == 1
        else (condition_label(study, c, "targeting"), item.capitalize())
        for item, c in keys
    ]
    rows = []
    for name, metric, stat, factor in _table_ii_rows(study):
        cells = []
        for item, c in keys:
            s = analysis.cell("targeting", item, c, metric)
            cells.append(_fmt(None if s is None else stat(s), 1, factor))
        rows.append((name, cells))
    return Table(
        "Targeting error with the swarm patterns, mean of the kept trials", "tab:targeting",
        columns, rows,
    )  # fmt: skip


def paper_comparison_i(study: StudyData, analysis: Analysis) -> Table | None:
    """Ours beside the paper's Table I (``ours / paper``) where the study has the paper's cells."""
    columns, cells_by_col = [], []
    for item in study.items("tracing"):
        for c in study.task_conditions("tracing"):
            cond = study.condition(c)
            paper = PAPER_TABLE_I.get((item, cond.input))
            if paper is None or cond.shape_assist != "off":
                continue
            columns.append((item.capitalize(), INPUT_LETTERS[cond.input]))
            ours = [analysis.cell("tracing", item, c, metric) for _, metric in TABLE_I_ROWS]
            cells_by_col.append(
                [
                    f"{_fmt(None if s is None else s.mean, 2)} / {p:.2f}"
                    for s, p in zip(ours, paper, strict=True)
                ]
            )
    if not columns:
        return None
    rows = [(name, [col[i] for col in cells_by_col]) for i, (name, _) in enumerate(TABLE_I_ROWS)]
    return Table("Table I: this study / the paper", "tab:error-paper", columns, rows)


def paper_comparison_ii(study: StudyData, analysis: Analysis) -> Table | None:
    """Ours beside the paper's Table II (``ours / paper``), for its patterns, one condition."""
    conds = study.task_conditions("targeting")
    items = [i for i in study.items("targeting") if i in PAPER_TABLE_II]
    if not conds or not items:
        return None
    paper_keys = {"Formation mean error, cm": "formation", "Time, s": "time",
                  "Mean formation centroid error, cm": "centroid mean",
                  "Max formation centroid error, cm": "centroid max"}  # fmt: skip
    rows = []
    for name, metric, stat, factor in _table_ii_rows(study):
        key = paper_keys.get(name, name.split(" mean")[0].lower())
        cells = []
        for item in items:
            s = analysis.cell("targeting", item, conds[0], metric)
            paper = PAPER_TABLE_II[item].get(key)
            ours = _fmt(None if s is None else stat(s), 1, factor)
            cells.append(f"{ours} / {DASH if paper is None else f'{paper:.1f}'}")
        rows.append((name, cells))
    columns = [("Target pattern", i.capitalize()) for i in items]
    return Table(
        f"Table II: this study ({conds[0]}) / the paper", "tab:targeting-paper", columns, rows
    )


def _p(p: float | None) -> str:
    if p is None:
        return DASH
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def _g(value: float | None) -> str:
    return DASH if value is None else f"{value:.3g}"


def describe_test(r: StatResult) -> str:
    """One Markdown bullet: the test, why it ran, its numbers; or why it could not run."""
    if r.missing:
        return f"- **{r.name}**: not computed, {r.missing}"
    df = f"({', '.join(f'{d:g}' for d in r.df)})" if r.df else ""
    effect = f", {r.effect_name} = {_g(r.effect)}" if r.effect_name else ""
    return (
        f"- **{r.name}**: {r.test} ({r.why}): {r.statistic_name}{df} = {_g(r.statistic)}, "
        f"{_p(r.p)}{effect}, n = {r.n}"
    )


def _summary_cells(s: Summary, digits: int, scale: float = 1.0) -> list[str]:
    ci = (
        DASH if s.ci_low is None or s.ci_high is None
        else f"[{s.ci_low * scale:.{digits}f}, {s.ci_high * scale:.{digits}f}]"
    )  # fmt: skip
    return [
        str(s.n_participants), str(s.n_trials), _fmt(s.mean, digits, scale),
        _fmt(s.sd, digits, scale), ci, _fmt(s.median, digits, scale), s.missing or "",
    ]  # fmt: skip


def _summary_head(counted: str = "trials") -> list[str]:
    return ["participants", counted, "mean", "sd", "95 % CI", "median", "not computed"]


def _descriptive(study: StudyData, analysis: Analysis) -> list[str]:
    lines = [
        "## Descriptive statistics", "",
        "Mean, sd and median over the kept trials; the 95 % CI (Student's t) is of the mean over "
        "the participants' means, each participant weighing once. Errors in cm, times in s; "
        f"item {ALL_ITEMS} = all items of the task.", "",
    ]  # fmt: skip
    for task in study.tasks():
        lines += [f"### {task.capitalize()}", ""]
        head = ["item", "condition", "metric", *_summary_head()]
        lines += [_md_row(head), _md_row(["---"] * len(head))]
        for cell in analysis.cells:
            if cell.task != task:
                continue
            in_cm = cell.metric.endswith("_m")
            metric = metric_label(task, cell.metric) + (" [cm]" if in_cm else " [s]")
            cells = _summary_cells(cell.summary, 1 if in_cm else 2, 100.0 if in_cm else 1.0)
            lines.append(_md_row([cell.item, cell.condition, metric, *cells]))
        lines.append("")
    return lines


def statistics_markdown(study: StudyData, analysis: Analysis) -> str:
    """statistics.md: descriptive statistics, every test with which ran and why, what is missing."""
    lines = [f"# Statistics of the study {study.name}", ""]
    lines += _overview(study)
    if analysis.notes:
        lines += ["## Not computed", "", *(f"- {n}" for n in analysis.notes), ""]
    lines += _descriptive(study, analysis)
    lines += [
        "## Tests", "",
        "A parametric test runs when the Shapiro-Wilk test of its residuals gives p ≥ 0.05 (or "
        "cannot be run); otherwise its rank-based alternative runs: Kruskal-Wallis for a one-way "
        "ANOVA, Wilcoxon signed-rank (2 conditions) or Friedman (3+) for a repeated-measures "
        "ANOVA. Likert answers are ordinal and always get the rank-based test.", "",
    ]  # fmt: skip
    families = [
        ("One-way ANOVA across items (as the paper)", "between"),
        ("Within participants, across conditions", "within"),
        ("Preference", "preference"),
    ]
    for title, family in families:
        chosen = [r for r in analysis.tests if r.family == family]
        if chosen:
            lines += [f"### {title}", "", *(describe_test(r) for r in chosen), ""]
    independence = [r for r in analysis.tests if r.family == "independence"]
    if independence:
        lines += _independence_table(independence)
    return "\n".join(lines) + "\n"


def _independence_table(results: Sequence[StatResult]) -> list[str]:
    lines = [
        "### Independence of the questionnaire answers (chi-square on answer frequencies, paper IV.B)",
        "", _md_row(["items (condition)", "χ²", "df", "p", "Cramér's V", "n", "not computed"]),
        _md_row(["---"] * 7),
    ]  # fmt: skip
    for r in results:
        df = ", ".join(f"{d:g}" for d in r.df)
        lines.append(
            _md_row(
                [r.name, _g(r.statistic), df or DASH, _p(r.p), _g(r.effect), str(r.n), r.missing]
            )
        )
    return [*lines, ""]


def _overview(study: StudyData) -> list[str]:
    active = study.active_participants()
    people = len(active)
    simulated = sum(p in study.simulated for p in active)
    registered = len(study.participants)
    simulated_text = f" ({simulated} simulated)" if simulated else ""
    if registered > people:
        simulated_text += f", {registered - people} more registered without data"
    incomplete = sum(not t.completed for t in study.trials)
    timed_out = f" ({incomplete} ran out of time)" if incomplete else ""
    conditions = ", ".join(
        f"{c.id} ({c.input}, {c.control_mode}, shape assist {c.shape_assist})"
        for c in study.conditions
    )
    return [
        f"{people} participant{'s' if people != 1 else ''} with data{simulated_text}; "
        f"{len(study.trials)} kept trials{timed_out} of {study.n_trials_stored} stored; "
        f"conditions: {conditions}.",
        "",
    ]


def questionnaires_markdown(study: StudyData, analysis: Analysis) -> str:
    """questionnaires.md: per item and condition median, mean and CI; raw and weighted TLX."""
    scale = "7-point Likert 1..7" if study.scale == "likert7" else "NASA 0..100"
    lines = [
        f"# Questionnaires of the study {study.name}",
        "",
        f"TLX scale: {scale}; Likert items 1..7.",
        "",
    ]
    if not analysis.answers:
        return "\n".join([*lines, "No questionnaire answers.", ""])
    head = ["questionnaire", "item", "condition", *_summary_head("answers")]
    lines += ["## Answers", "", _md_row(head), _md_row(["---"] * len(head))]
    for a in analysis.answers:
        lines.append(_md_row([a.questionnaire, a.item, a.condition, *_summary_cells(a.summary, 2)]))
    lines += ["", "## NASA-TLX", "", "Raw TLX: the mean of the six subscales. Weighted TLX: each "
              "subscale's rating times the times it was chosen in the 15 pairwise comparisons, "
              "summed, over 15.", ""]  # fmt: skip
    asked = any(a.questionnaire == "tlx_pairs" for a in study.answers)
    if not asked:
        lines += ["No weighted TLX: the pairwise comparisons were not asked.", ""]
    head = ["condition", "score", *_summary_head("scores")]
    lines += [_md_row(head), _md_row(["---"] * len(head))]
    kinds = ("raw TLX", "weighted TLX") if asked else ("raw TLX",)
    for t in analysis.tlx:
        for kind, s in zip(kinds, (t.raw, t.weighted), strict=False):
            cells = _summary_cells(s, 2) if s is not None else [DASH] * 6 + [t.missing]
            lines.append(_md_row([t.condition, kind, *cells]))
    if analysis.preference_counts:
        lines += [
            "",
            "## Preference",
            "",
            _md_row(["condition", "chosen by"]),
            _md_row(["---"] * 2),
        ]
        lines += [_md_row([c, str(n)]) for c, n in analysis.preference_counts.items()]
    return "\n".join([*lines, ""])


def report_markdown(
    study: StudyData, analysis: Analysis, texts: dict[str, str], figure_paths: Sequence[Path],
    out: Path,
) -> str:  # fmt: skip
    """report.md: the tables, the paper's beside ours, the figures, questionnaires, statistics."""
    lines = [f"# User study {study.name}: report", "", *_overview(study)]
    if analysis.notes:
        lines += ["Not computed: " + "; ".join(analysis.notes) + ".", ""]
    lines += _overall(study, analysis)
    lines += ["## Tracing (Table I)", "", texts["table1.md"]]
    paper_i = paper_comparison_i(study, analysis)
    if paper_i is not None:
        lines += [
            "For reference, the paper's Table I beside ours (ours / paper):",
            "",
            paper_i.markdown(),
        ]
    lines += ["## Targeting (Table II)", "", texts["table2.md"]]
    paper_ii = paper_comparison_ii(study, analysis)
    if paper_ii is not None:
        lines += [
            "For reference, the paper's Table II beside ours (ours / paper):",
            "",
            paper_ii.markdown(),
        ]
    pngs = [p for p in figure_paths if p.suffix == ".png"]
    if pngs:
        lines += ["## Figures", ""]
        for p in pngs:
            rel = p.relative_to(out).as_posix()
            lines += [f"![{figures.caption(p.stem)}]({rel})", "", f"*{figures.caption(p.stem)}* "
                      f"([SVG]({Path(rel).with_suffix('.svg').as_posix()}))", ""]  # fmt: skip
    lines += [_demote(texts["questionnaires.md"]), _demote(texts["statistics.md"])]
    return "\n".join(lines)


def _overall(study: StudyData, analysis: Analysis) -> list[str]:
    """The overall mean error of each condition with its CI, as the paper's text gives them."""
    lines = []
    for task, metric, what in (
        ("tracing", "mean_error_m", "mean error"),
        ("targeting", "mean_error_m", "formation mean error"),
        ("targeting", "centroid_error_m", "centroid error"),
    ):
        for c in study.task_conditions(task):
            s = analysis.cell(task, ALL_ITEMS, c, metric)
            if s is None:
                continue
            ci = (
                f" (95 % CI {s.ci_low * 100:.1f} to {s.ci_high * 100:.1f} cm)"
                if s.ci_low is not None and s.ci_high is not None else ""
            )  # fmt: skip
            paper = PAPER_OVERALL.get((task, metric, study.condition(c).input), "")
            paper = f"; the paper: {paper}" if paper else ""
            lines.append(
                f"- {task}, {c}: {what} {s.mean * 100:.1f} cm{ci} over {s.n_trials} kept trials "
                f"of {s.n_participants} participant{'s' if s.n_participants != 1 else ''}{paper}"
            )
    return ["## Overall", "", *lines, ""] if lines else []


def _demote(markdown: str) -> str:
    """Headings one level down, to nest a document inside the report."""
    return (
        "\n".join("#" + line if line.startswith("#") else line for line in markdown.splitlines())
        + "\n"
    )
