"""The study file: a TOML description of a user study, checked whole when it loads.

A study (paper IV) has conditions (input hand or mouse, control mode drawing or formation, shape
assist), tasks (tracing patterns or path files; targeting formations) with their repetitions,
the order of conditions across participants, how many attempts count (``keep_best``) and the
questionnaire settings. Every unknown key and every bad value is a
:class:`~swarmpaint.errors.ConfigError` naming the key and what is allowed.

Counterbalancing (``order``): ``latin_square`` gives participant ``k`` (its ``order_index``) row
``k mod rows`` of a balanced Latin square (Williams design: for an even number of conditions
every condition comes once in every position and follows every other condition exactly once; for
an odd number the square and its mirror image together, 2n rows); ``fixed`` keeps the file's
order; ``random`` shuffles it with the ``order_index`` as seed. A participant's plan is the list
of trials in the order they are run: conditions in that order, and within a condition its tasks
in file order, each item's repetitions one after the other.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.files import read_text
from swarmpaint.study.questionnaires import likert_item
from swarmpaint.trajectory.csvio import read_drawn_csv
from swarmpaint.trajectory.processing import screen_to_world

FloatArray = npt.NDArray[np.float64]

INPUTS = ("hand", "mouse")
CONTROL_MODES = ("drawing", "formation")
SHAPE_ASSISTS = ("off", "suggest", "automatic")
ORDERS = ("latin_square", "fixed", "random")
TASK_KINDS = ("tracing", "targeting")
PATTERNS = ("square", "circle", "triangle")
"""Built-in tracing patterns (paper IV.A, Table I)."""
FORMATIONS = ("line", "triangle")
"""Targeting patterns (paper IV.B, Table II)."""
SCALES = ("likert7", "nasa")
BUILTIN_LIKERT = {"intuitiveness": "How intuitive was this way of controlling the swarm?"}
"""Extra Likert items known by id (the paper's intuitiveness question)."""
EXAMPLE = "paper.toml"
"""The bundled study file reproducing paper IV."""

_TOP = {"name", "order", "keep_best", "questionnaire", "conditions", "tasks"}
_QUESTIONNAIRE = {"scale", "weighted", "likert", "preference", "items"}
_CONDITION = {"id", "input", "control_mode", "shape_assist"}
_TASK = {"kind", "conditions", "items", "size_m", "repetitions", "time_limit_s", "n_drones"}
_ITEM = {"id", "text"}


@dataclass(frozen=True)
class Condition:
    """One way of working: the input device and the control mode."""

    id: str
    input: str
    """``hand`` (gestures in front of the camera) or ``mouse`` (the operator screen)."""
    control_mode: str
    """``drawing`` (trajectory drawing mode) or ``formation`` (formation mode)."""
    shape_assist: str = "off"
    """``off``, ``suggest`` or ``automatic`` (``trajectory.shape_assist`` during the condition)."""


@dataclass(frozen=True)
class Task:
    """A task run under some conditions: its items, each repeated ``repetitions`` times."""

    kind: str
    conditions: tuple[str, ...]
    items: tuple[str, ...]
    """Tracing: pattern names or path files (as written); targeting: formation names."""
    size_m: float = 1.0
    """Tracing: width and height of a built-in pattern [m]."""
    repetitions: int = 1
    time_limit_s: float = 60.0
    """Longest time from the trial's start to the path sent (tracing) or the thumbs up [s]."""
    n_drones: int = 3
    """Targeting: drones in the formation (and targets on the floor)."""


@dataclass(frozen=True)
class LikertItem:
    """An extra 7-point Likert question asked after each condition."""

    id: str
    text: str


@dataclass(frozen=True)
class QuestionnaireSettings:
    """What is asked after each condition (paper IV.C)."""

    scale: str = "likert7"
    """``likert7`` (the paper's 7-point TLX scales) or ``nasa`` (0..100 in steps of 5)."""
    weighted: bool = False
    """Ask the 15 pairwise comparisons of the weighted NASA-TLX (after the first condition)."""
    likert: tuple[LikertItem, ...] = (LikertItem("intuitiveness", BUILTIN_LIKERT["intuitiveness"]),)
    preference: bool = True
    """Ask which condition the participant preferred, after the last one (2+ conditions)."""


@dataclass(frozen=True)
class PlannedTrial:
    """One trial of a participant's plan."""

    index: int
    """Position in the plan, from 0."""
    condition: Condition
    task: Task
    item: str
    """The item name stored with the trial: a pattern, a path file's stem, or a formation."""
    repetition: int
    """1 for the first attempt at this item under this condition."""


@dataclass(frozen=True)
class Study:
    """A checked study file."""

    name: str
    order: str
    keep_best: int
    """Attempts kept per participant, condition, task and item (the lowest errors); 0: all."""
    questionnaire: QuestionnaireSettings
    conditions: tuple[Condition, ...]
    tasks: tuple[Task, ...]
    text: str
    """The study file as written (stored in the database)."""
    path_files: dict[str, FloatArray]
    """Ground truth ``(m, 3)`` [m] of each path-file item, by the item as written."""

    def condition(self, condition_id: str) -> Condition:
        """The condition called ``condition_id``."""
        for c in self.conditions:
            if c.id == condition_id:
                return c
        raise ConfigError(f"no condition {condition_id!r}; the study has {self.condition_ids}")

    @property
    def condition_ids(self) -> list[str]:
        """Condition ids in file order."""
        return [c.id for c in self.conditions]


def item_name(item: str) -> str:
    """The name a trial stores for ``item``: a path file's stem, else the item itself."""
    return Path(item).stem if item.lower().endswith(".csv") else item


def load_study(path: str | Path, cfg: Config | None = None) -> Study:
    """The study file at ``path`` (path files are found relative to its folder)."""
    p = Path(path)
    text = read_text(p, "study file", ConfigError)
    return parse_study(text, p.parent, str(p), cfg)


def bundled_study_text() -> str:
    """The text of the bundled study file reproducing paper IV."""
    return (resources.files("swarmpaint.study") / "examples" / EXAMPLE).read_text(encoding="utf-8")


def parse_study(
    text: str, base_dir: Path = Path("."), source: str = "study file", cfg: Config | None = None
) -> Study:
    """A :class:`Study` from TOML ``text``; ``ConfigError`` naming ``source`` and the bad key."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source} is nested too deeply to be a study file") from None
    try:
        return _study(data, text, base_dir, cfg or Config())
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _study(data: dict[str, Any], text: str, base_dir: Path, cfg: Config) -> Study:
    _keys(data, _TOP, "the top level")
    name = _string(data, "name", "", None)
    if not name:
        raise ConfigError('name is missing: give the study a name, e.g. name = "paper"')
    if not name.isprintable() or len(name) > 200:
        raise ConfigError(f"name = {name[:60]!r}: give one line of at most 200 characters")
    conditions = tuple(
        _condition(c, f"conditions[{i}]") for i, c in enumerate(_tables(data, "conditions"))
    )
    if not conditions:
        raise ConfigError("no [[conditions]]: a study needs at least one condition")
    ids = [c.id for c in conditions]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ConfigError(f"conditions: the id {dup[0]!r} is used twice; ids must be unique")
    tasks = tuple(_task(t, f"tasks[{i}]", ids) for i, t in enumerate(_tables(data, "tasks")))
    if not tasks:
        raise ConfigError("no [[tasks]]: a study needs at least one task")
    for c in conditions:
        if not any(c.id in t.conditions for t in tasks):
            raise ConfigError(f"condition {c.id!r} is in no task: add it to a task or remove it")
    _check_modes(conditions, tasks)
    _check_items_unique(conditions, tasks)
    keep_best = _integer(data, "keep_best", 3, "keep_best", 0, 1000)
    return Study(
        name,
        _string(data, "order", "latin_square", ORDERS),
        keep_best,
        _questionnaire(data.get("questionnaire", {}), "questionnaire"),
        conditions,
        tasks,
        text,
        _path_files(tasks, base_dir, cfg),
    )


def _keys(table: Any, allowed: set[str], where: str) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
        )


def _tables(data: dict[str, Any], key: str) -> list[Any]:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise ConfigError(f"{key} must be an array of tables ([[{key}]]), got a single value")
    return value


def _string(
    table: dict[str, Any], key: str, default: str, choices: tuple[str, ...] | None, where: str = ""
) -> str:
    value = table.get(key, default)
    name = f"{where}.{key}" if where else key
    if not isinstance(value, str):
        raise ConfigError(f"{name} = {value!r} must be a string")
    if choices is not None and value not in choices:
        raise ConfigError(f"{name} = {value!r}: allowed values are {', '.join(choices)}")
    return value


def _integer(table: dict[str, Any], key: str, default: int, name: str, lo: int, hi: int) -> int:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{name} = {value!r}: expected a whole number from {lo} to {hi}")
    return value


def _number(
    table: dict[str, Any], key: str, default: float, name: str, lo: float, hi: float
) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not lo <= value <= hi:
        raise ConfigError(f"{name} = {value!r}: expected a number from {lo:g} to {hi:g}")
    return float(value)


def _boolean(table: dict[str, Any], key: str, default: bool, name: str) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise ConfigError(f"{name} = {value!r}: expected true or false")
    return value


def _strings(table: dict[str, Any], key: str, name: str) -> tuple[str, ...]:
    value = table.get(key)
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{name} must be a non-empty list of strings, got {value!r}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{name} lists an entry twice: {value!r}")
    return tuple(value)


def _condition(table: Any, where: str) -> Condition:
    _keys(table, _CONDITION, where)
    cid = _string(table, "id", "", None, where)
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", cid):
        raise ConfigError(
            f"{where}.id = {cid!r}: expected 1-40 letters, digits, '-' or '_', e.g. 'hand-drawing'"
        )
    return Condition(
        cid,
        _string(table, "input", "", INPUTS, where),
        _string(table, "control_mode", "", CONTROL_MODES, where),
        _string(table, "shape_assist", "off", SHAPE_ASSISTS, where),
    )


def _task(table: Any, where: str, condition_ids: list[str]) -> Task:
    _keys(table, _TASK, where)
    kind = _string(table, "kind", "", TASK_KINDS, where)
    conditions = _strings(table, "conditions", f"{where}.conditions")
    for c in conditions:
        if c not in condition_ids:
            raise ConfigError(
                f"{where}.conditions names {c!r}, which is no condition; "
                f"the conditions are {', '.join(condition_ids)}"
            )
    items = _strings(table, "items", f"{where}.items")
    allowed = PATTERNS if kind == "tracing" else FORMATIONS
    for item in items:
        if item not in allowed and not (kind == "tracing" and item.lower().endswith(".csv")):
            extra = " or a path file (.csv)" if kind == "tracing" else ""
            raise ConfigError(
                f"{where}.items: {item!r} is not a {kind} item; allowed: {', '.join(allowed)}{extra}"
            )
    names = [item_name(i) for i in items]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}.items: two items have the same name {names!r}")
    return Task(
        kind,
        conditions,
        items,
        _number(table, "size_m", 1.0, f"{where}.size_m", 0.1, 1.8),
        _integer(table, "repetitions", 1, f"{where}.repetitions", 1, 100),
        _number(
            table,
            "time_limit_s",
            60.0 if kind == "tracing" else 120.0,
            f"{where}.time_limit_s",
            1.0,
            3600.0,
        ),
        _integer(table, "n_drones", 3, f"{where}.n_drones", 1, 12),
    )


def _check_modes(conditions: tuple[Condition, ...], tasks: tuple[Task, ...]) -> None:
    """Tracing needs drawing-mode conditions, targeting hand formation control."""
    by_id = {c.id: c for c in conditions}
    for i, task in enumerate(tasks):
        for cid in task.conditions:
            c = by_id[cid]
            wanted = "drawing" if task.kind == "tracing" else "formation"
            if c.control_mode != wanted:
                raise ConfigError(
                    f"tasks[{i}] ({task.kind}) runs under {cid!r}, whose control_mode is "
                    f"{c.control_mode!r}: {task.kind} needs control_mode = {wanted!r}"
                )
            if task.kind == "targeting" and c.input != "hand":
                raise ConfigError(
                    f"tasks[{i}] (targeting) runs under {cid!r}, whose input is {c.input!r}: "
                    'formations are placed by hand (input = "hand")'
                )
    drones = {t.n_drones for t in tasks if t.kind == "targeting"}
    if len(drones) > 1:
        raise ConfigError(
            f"targeting tasks use {sorted(drones)} drones: one swarm flies a study, "
            "give every targeting task the same n_drones"
        )


def _check_items_unique(conditions: tuple[Condition, ...], tasks: tuple[Task, ...]) -> None:
    """A trial is stored by condition, task kind, item name and repetition: two tasks of one kind
    under one condition may not share an item name (``square`` twice, ``square`` and
    ``square.csv``, or ``a/p.csv`` and ``b/p.csv``)."""
    for c in conditions:
        seen: dict[tuple[str, str], int] = {}
        for i, task in enumerate(tasks):
            if c.id not in task.conditions:
                continue
            for item in task.items:
                name = item_name(item)
                first = seen.setdefault((task.kind, name), i)
                if first != i:
                    shown = repr(item) if name == item else f"{item!r} (stored as {name!r})"
                    raise ConfigError(
                        f"tasks[{i}].items: {shown} is an item of tasks[{first}] too, both under "
                        f"condition {c.id!r}: trials are kept by item name, so give one task "
                        "other items, rename the path file or merge the two tasks"
                    )


def _questionnaire(table: Any, where: str) -> QuestionnaireSettings:
    _keys(table, _QUESTIONNAIRE, where)
    likert: list[LikertItem] = []
    named = table.get("likert", ["intuitiveness"])
    if not isinstance(named, list) or not all(isinstance(v, str) for v in named):
        raise ConfigError(
            f'{where}.likert must be a list of item ids, e.g. ["intuitiveness"], got {named!r}'
        )
    for item in named:
        if item not in BUILTIN_LIKERT:
            raise ConfigError(
                f"{where}.likert: {item!r} is not a built-in item ({', '.join(BUILTIN_LIKERT)}); "
                "define it in [[questionnaire.items]] with id and text"
            )
        likert.append(LikertItem(item, BUILTIN_LIKERT[item]))
    items = table.get("items", [])
    if not isinstance(items, list):
        raise ConfigError(f"{where}.items must be an array of tables ([[{where}.items]])")
    for i, extra in enumerate(items):
        w = f"{where}.items[{i}]"
        _keys(extra, _ITEM, w)
        likert.append(
            LikertItem(_string(extra, "id", "", None, w), _string(extra, "text", "", None, w))
        )
        if not likert[-1].id or not likert[-1].text:
            raise ConfigError(f"{w}: id and text must both be given")
        try:  # the rules the questionnaire will apply, checked before anything is flown
            likert_item(likert[-1].id, likert[-1].text)
        except InputDataError as exc:
            raise ConfigError(f"{w}: {exc}") from None
    ids = [x.id for x in likert]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{where}: a Likert item id is used twice: {ids!r}")
    return QuestionnaireSettings(
        _string(table, "scale", "likert7", SCALES, where),
        _boolean(table, "weighted", False, f"{where}.weighted"),
        tuple(likert),
        _boolean(table, "preference", True, f"{where}.preference"),
    )


def _path_files(tasks: tuple[Task, ...], base_dir: Path, cfg: Config) -> dict[str, FloatArray]:
    """Each path-file item read with the drawn-path CSV reader and mapped to metres (Eq. 1)."""
    out: dict[str, FloatArray] = {}
    for task in tasks:
        for item in task.items:
            if item in PATTERNS or item in FORMATIONS or item in out:
                continue
            path = Path(item) if Path(item).is_absolute() else base_dir / item
            try:
                _, points_px, _ = read_drawn_csv(path, cfg.screen)
            except InputDataError as exc:
                raise ConfigError(f"tracing item {item!r}: {exc}") from None
            if len(points_px) < 2:
                raise ConfigError(f"tracing item {item!r}: {path} has fewer than 2 points")
            out[item] = screen_to_world(points_px, None, cfg.screen, cfg.zone)
    return out


def williams_square(n: int) -> list[list[int]]:
    """A balanced Latin square of ``n`` conditions (rows: orders of ``0..n-1``).

    Williams (1949): the first row is 0, 1, n-1, 2, n-2, ...; row ``r`` adds ``r`` mod ``n``.
    For even ``n`` each condition follows every other exactly once; for odd ``n`` the mirrored
    rows are appended, which balances the carry-over across the 2n rows.
    """
    if n < 1:
        raise ValueError("a Latin square needs at least one condition")
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1 and n > 1:
        rows += [row[::-1] for row in rows]
    return rows


def condition_order(study: Study, order_index: int) -> list[Condition]:
    """The conditions in the order participant ``order_index`` runs them (module docstring)."""
    conditions = list(study.conditions)
    if study.order == "fixed":
        return conditions
    if study.order == "random":
        perm = np.random.default_rng(order_index).permutation(len(conditions))
        return [conditions[int(i)] for i in perm]
    square = williams_square(len(conditions))
    return [conditions[i] for i in square[order_index % len(square)]]


def plan(study: Study, order_index: int) -> list[PlannedTrial]:
    """Every trial of participant ``order_index``, in the order they are run."""
    trials: list[PlannedTrial] = []
    for condition in condition_order(study, order_index):
        for task in study.tasks:
            if condition.id not in task.conditions:
                continue
            for item in task.items:
                for rep in range(1, task.repetitions + 1):
                    trials.append(PlannedTrial(len(trials), condition, task, item_name(item), rep))
    return trials


def ground_truth_item(task: Task, name: str) -> str:
    """The item as written in the study file for the stored item ``name``."""
    for item in task.items:
        if item_name(item) == name:
            return item
    raise ConfigError(f"the task has no item {name!r}")
