"""The questionnaires asked after each condition of a study, and the checking of their answers.

Paper IV.A ("User Experience Evaluation") asked seven questions after each control interface: the
six subscales of the unweighted NASA Task Load Index (mental, physical and temporal demand,
performance, effort, frustration) and an extra "intuitiveness" item, each on a 7-point Likert
scale, with the paper's texts and anchors kept here word for word. A study may instead use the
NASA scale (0..100 in steps of 5), ask the 15 pairwise comparisons of the weighted TLX (once, after
the first condition), add Likert items of its own, and ask which condition the participant
preferred (after the last one, when there are two or more). A comments box is always offered.

:func:`questionnaire_for` builds the plain-data questionnaire that the operator page renders (the
snapshot's ``study.questionnaire``); :func:`validate_answers` checks the page's answers against
that same dict and turns them into the rows of the study database's ``answer`` table. Every
refusal is one line naming the field and what is allowed, since it is shown to the participant.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from typing import Any, NamedTuple

from swarmpaint.errors import InputDataError

MAX_TEXT_CHARS = 2000
"""Longest free-text answer (comments) and longest id accepted [characters]."""
TLX = "tlx"
TLX_PAIRS = "tlx_pairs"
LIKERT = "likert"
PREFERENCE = "preference"
COMMENTS = "comments"
ANSWER_KEYS: tuple[str, ...] = (TLX, TLX_PAIRS, LIKERT, PREFERENCE, COMMENTS)
"""The questionnaire ids an answer set may hold, in the order their rows are returned."""
PREFERENCE_ITEM = "prefer"
COMMENTS_ITEM = "text"
PAIR_SEPARATOR = "|"
_ITEM_ID = re.compile(r"[a-z][a-z0-9_]{0,39}")


@dataclass(frozen=True)
class Scale:
    """A rating scale: the allowed values are ``low_value``, ``low_value + step``, ... ``high_value``."""

    id: str
    low_value: int
    high_value: int
    step: int

    def check(self, value: Any, where: str) -> float:
        """``value`` as a float when it is a number on this scale (rounding error of a float
        removed); InputDataError naming ``where`` otherwise."""
        allowed = f"{self.low_value}..{self.high_value} in steps of {self.step}"
        if type(value) is not int and type(value) is not float:
            raise InputDataError(f"{where} must be a number {allowed}, got {_shown(value)}")
        if not math.isfinite(value) or not self.low_value <= value <= self.high_value:
            raise InputDataError(f"{where} = {value} is out of range: answer {allowed}")
        steps = (value - self.low_value) / self.step
        if abs(steps - round(steps)) > 1e-9:
            raise InputDataError(f"{where} = {value} is not on the scale: answer {allowed}")
        return float(self.low_value + round(steps) * self.step)


SCALES: dict[str, Scale] = {
    "likert7": Scale("likert7", 1, 7, 1),
    "nasa": Scale("nasa", 0, 100, 5),
}
"""The TLX scales: the paper's 7-point Likert scale, or the NASA scale of 0..100 in steps of 5."""
LIKERT7 = SCALES["likert7"]


@dataclass(frozen=True)
class Item:
    """One rated question: its id (the database's ``answer.item``), title, text and anchors."""

    id: str
    title: str
    text: str
    low: str = "Low"
    high: str = "High"

    def __post_init__(self) -> None:
        if not _ITEM_ID.fullmatch(self.id):
            raise InputDataError(
                f"questionnaire item id {_shown(self.id)} is not valid: use 1 to 40 lower-case "
                "letters, digits and _, starting with a letter"
            )
        for name in ("title", "text", "low", "high"):
            text = getattr(self, name)
            if not isinstance(text, str) or not 0 < len(text) <= MAX_TEXT_CHARS:
                raise InputDataError(
                    f"questionnaire item {self.id}: {name} must be text of 1 to "
                    f"{MAX_TEXT_CHARS} characters"
                )


TLX_ITEMS: tuple[Item, ...] = (
    Item(
        "mental",
        "Mental Demand",
        "How much perceptual and mental activity was required for the swarm control (e.g. "
        "measuring, deciding, and etc.)? Was this task simple or complex?",
    ),
    Item(
        "physical",
        "Physical Demand",
        "How much physical activity was required during the teleoperation?",
    ),
    Item(
        "temporal",
        "Temporal Demand",
        "How much time pressure did you feel due to the response time at which the drones "
        "performed their task?",
    ),
    Item(
        "performance",
        "Overall Performance",
        "How successful do you think you accomplished the task? How satisfied are you with your "
        "performance?",
        low="Perfect",
        high="Failure",
    ),
    Item(
        "effort",
        "Effort",
        "Was it hard for you to fulfill the task (mentally and physically) with your level of "
        "success?",
    ),
    Item(
        "frustration",
        "Frustration Level",
        "Did you feel stressed or annoyed during the task or did you feel complacent and relaxed?",
    ),
)
"""The six NASA-TLX subscales with the paper's questions and anchors, in the canonical order."""
TLX_SUBSCALES: tuple[str, ...] = tuple(item.id for item in TLX_ITEMS)
TLX_PAIR_LIST: tuple[tuple[str, str], ...] = tuple(itertools.combinations(TLX_SUBSCALES, 2))
"""The 15 pairwise comparisons of the weighted TLX, in the canonical order of the subscales."""

BUILTIN_LIKERT: dict[str, Item] = {
    "intuitiveness": Item(
        "intuitiveness",
        "Intuitiveness",
        "How natural was the experience? How intuitive did you find gesture combinations for "
        "drones control?",
        low="Intuitive",
        high="Artificial",
    ),
}
"""Likert items a study can name by id alone (paper IV.A's extra item)."""


def likert_item(item_id: str, text: str | None = None, title: str | None = None) -> Item:
    """A Likert item: a built-in one by id alone, or a study's own item with its ``text``.

    A study's own item is rated from "Strongly disagree" to "Strongly agree" (its text is a
    statement); raises InputDataError for an unknown built-in id or a clash with a TLX subscale.
    """
    if item_id in TLX_SUBSCALES:
        raise InputDataError(
            f"questionnaire item {item_id!r} is a TLX subscale, asked anyway: "
            "give the extra Likert item another id"
        )
    if text is None:
        if item_id not in BUILTIN_LIKERT:
            raise InputDataError(
                f"questionnaire.likert names {_shown(item_id)}, which is not a built-in item "
                f"({', '.join(BUILTIN_LIKERT)}): define it with an id and a text"
            )
        return BUILTIN_LIKERT[item_id]
    default_title = item_id.replace("_", " ").capitalize()
    return Item(
        item_id, title or default_title, text, low="Strongly disagree", high="Strongly agree"
    )


@dataclass(frozen=True)
class QuestionnaireSettings:
    """What a study asks after each condition (the study file's ``[questionnaire]`` table).

    ``conditions`` are the study's condition ids, in the study file's order: the choices of the
    preference question, asked after the last condition when ``preference`` is on and there are
    two or more of them.
    """

    scale: str = "likert7"  # "likert7" (1..7, the paper's) or "nasa" (0..100, step 5)
    weighted: bool = False  # ask the 15 pairwise comparisons (weighted TLX) once
    likert_items: tuple[Item, ...] = (BUILTIN_LIKERT["intuitiveness"],)
    preference: bool = True  # ask which condition was preferred, after the last one
    conditions: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.scale not in SCALES:
            raise InputDataError(
                f"questionnaire.scale {_shown(self.scale)} is unknown: use one of "
                f"{', '.join(SCALES)}"
            )
        ids = [item.id for item in self.likert_items]
        repeated = sorted({i for i in ids if ids.count(i) > 1} | (set(ids) & set(TLX_SUBSCALES)))
        if repeated:
            raise InputDataError(
                f"questionnaire items {', '.join(repeated)} are asked twice: give each its own id"
            )
        if len(set(self.conditions)) != len(self.conditions):
            raise InputDataError("questionnaire conditions repeat an id: list each condition once")


class AnswerRow(NamedTuple):
    """One row of the study database's ``answer`` table, less participant, condition and time."""

    questionnaire: str
    item: str
    value: float | None
    text: str | None


def pair_id(pair: tuple[str, str] | list[str]) -> str:
    """The answer id of a pairwise comparison, e.g. ``"mental|physical"``."""
    return PAIR_SEPARATOR.join(pair)


def questionnaire_for(
    settings: QuestionnaireSettings, condition_id: str, is_last: bool, pairs_done: bool
) -> dict[str, Any]:
    """The questionnaire to ask after ``condition_id``, as the page's plain-data dict.

    ``is_last``: this is the study's last condition for the participant (the preference question
    comes then); ``pairs_done``: the pairwise comparisons were answered already (they are asked
    once, after the first condition, when ``settings.weighted``). ``pairs`` is an empty list and
    ``preference`` None when not asked.
    """
    if settings.conditions and condition_id not in settings.conditions:
        raise InputDataError(
            f"condition {_shown(condition_id)} is not in the study: use one of "
            f"{', '.join(settings.conditions)}"
        )
    scale = SCALES[settings.scale]
    items = [_item_dict(TLX, item, scale) for item in TLX_ITEMS]
    items += [_item_dict(LIKERT, item, LIKERT7) for item in settings.likert_items]
    pairs = [list(p) for p in TLX_PAIR_LIST] if settings.weighted and not pairs_done else []
    ask_preference = settings.preference and is_last and len(settings.conditions) >= 2
    return {
        "condition": condition_id,
        "scale": scale.id,
        "weighted": settings.weighted,
        "items": items,
        "pairs": pairs,
        "preference": list(settings.conditions) if ask_preference else None,
        "comments": True,
    }


def _item_dict(questionnaire: str, item: Item, scale: Scale) -> dict[str, Any]:
    return {
        "questionnaire": questionnaire,
        "id": item.id,
        "title": item.title,
        "text": item.text,
        "low": item.low,
        "high": item.high,
        "min": scale.low_value,
        "max": scale.high_value,
        "step": scale.step,
    }


def validate_answers(questionnaire: dict[str, Any], answers: Any) -> list[AnswerRow]:
    """The answer rows of ``answers`` to ``questionnaire`` (a :func:`questionnaire_for` dict).

    ``answers`` is the page's ``{"tlx": {"mental": 3, ...}, "tlx_pairs": {"mental|physical":
    "mental", ...}, "likert": {...}, "preference": "hand-drawing", "comments": "..."}``. Every
    rated item and every asked pair must be answered, the preference too when asked; comments
    are optional (absent or blank: no row). Rows come in the order of :data:`ANSWER_KEYS`, items
    in the questionnaire's order. Raises InputDataError naming the first wrong field.
    """
    if not isinstance(answers, dict):
        raise InputDataError(f"answers must be an object of questionnaires, got {_shown(answers)}")
    asked = _asked(questionnaire)
    unknown = [k for k in answers if k not in asked]
    if unknown:
        raise InputDataError(
            f"answers.{_key(unknown[0])} is not asked here: this questionnaire asks "
            f"{', '.join(asked)}"
        )
    rows: list[AnswerRow] = []
    for key in asked:
        if key in (TLX, LIKERT):
            rows += _rated_rows(key, questionnaire, answers.get(key))
        elif key == TLX_PAIRS:
            rows += _pair_rows(questionnaire["pairs"], answers.get(key))
        elif key == PREFERENCE:
            rows.append(_preference_row(questionnaire["preference"], answers.get(key)))
        else:
            rows += _comment_rows(answers.get(key))
    return rows


def _asked(questionnaire: dict[str, Any]) -> list[str]:
    """The answer keys ``questionnaire`` asks, in :data:`ANSWER_KEYS` order."""
    present = {item["questionnaire"] for item in questionnaire["items"]}
    if questionnaire.get("pairs"):
        present.add(TLX_PAIRS)
    if questionnaire.get("preference"):
        present.add(PREFERENCE)
    if questionnaire.get("comments"):
        present.add(COMMENTS)
    return [k for k in ANSWER_KEYS if k in present]


def _rated_rows(key: str, questionnaire: dict[str, Any], given: Any) -> list[AnswerRow]:
    items = [item for item in questionnaire["items"] if item["questionnaire"] == key]
    given = _object(given, f"answers.{key}", "item ids to ratings")
    ids = [item["id"] for item in items]
    for name in given:
        if name not in ids:
            raise InputDataError(
                f"answers.{key}.{_key(name)} is not an item of this questionnaire: "
                f"items are {', '.join(ids)}"
            )
    rows = []
    for item in items:
        where = f"answers.{key}.{item['id']}"
        scale = Scale("", item["min"], item["max"], item["step"])
        if item["id"] not in given:
            raise InputDataError(
                f"{where} is missing: rate {item['title']} from {scale.low_value} "
                f"({item['low']}) to {scale.high_value} ({item['high']})"
            )
        rows.append(AnswerRow(key, item["id"], scale.check(given[item["id"]], where), None))
    return rows


def _pair_rows(pairs: list[list[str]], given: Any) -> list[AnswerRow]:
    given = _object(given, f"answers.{TLX_PAIRS}", "pairs to the chosen subscale")
    ids = [pair_id(p) for p in pairs]
    for name in given:
        if name not in ids:
            raise InputDataError(
                f"answers.{TLX_PAIRS}.{_key(name)} is not one of the 15 comparisons: "
                f"use ids like {ids[0]}"
            )
    rows = []
    for pair, name in zip(pairs, ids, strict=True):
        where = f"answers.{TLX_PAIRS}.{name}"
        if name not in given:
            raise InputDataError(f"{where} is missing: choose {pair[0]} or {pair[1]}")
        if given[name] not in pair:
            raise InputDataError(
                f"{where} = {_shown(given[name])} is not one of the pair: "
                f"choose {pair[0]} or {pair[1]}"
            )
        rows.append(AnswerRow(TLX_PAIRS, name, None, given[name]))
    return rows


def _preference_row(choices: list[str], given: Any) -> AnswerRow:
    where = f"answers.{PREFERENCE}"
    if given is None:
        raise InputDataError(f"{where} is missing: choose one of {', '.join(choices)}")
    if given not in choices:
        raise InputDataError(
            f"{where} = {_shown(given)} is not a condition of the study: "
            f"choose one of {', '.join(choices)}"
        )
    return AnswerRow(PREFERENCE, PREFERENCE_ITEM, None, given)


def _comment_rows(given: Any) -> list[AnswerRow]:
    where = f"answers.{COMMENTS}"
    if given is None:
        return []
    if not isinstance(given, str):
        raise InputDataError(f"{where} must be text, got {_shown(given)}")
    if len(given) > MAX_TEXT_CHARS:
        raise InputDataError(
            f"{where} is {len(given)} characters long: write at most {MAX_TEXT_CHARS}"
        )
    return [AnswerRow(COMMENTS, COMMENTS_ITEM, None, given)] if given.strip() else []


def _object(value: Any, where: str, what: str) -> dict[str, Any]:
    if value is None:
        raise InputDataError(f"{where} is missing: send an object of {what}")
    if not isinstance(value, dict):
        raise InputDataError(f"{where} must be an object of {what}, got {_shown(value)}")
    return value


def _key(name: Any) -> str:
    text = str(name)
    return text if len(text) <= 40 else text[:40] + "…"


def _shown(value: Any) -> str:
    if isinstance(value, str):
        return repr(value if len(value) <= 40 else value[:40] + "…")
    if value is None:
        return "nothing"
    if isinstance(value, bool | int | float):
        return f"{value!r} ({type(value).__name__})"
    return f"a value of type {type(value).__name__}"
