"""The study questionnaires: the paper's items, the scales, and the checking of answers."""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmpaint.errors import InputDataError
from swarmpaint.study.questionnaires import (
    BUILTIN_LIKERT,
    MAX_TEXT_CHARS,
    SCALES,
    TLX_PAIR_LIST,
    TLX_SUBSCALES,
    AnswerRow,
    QuestionnaireSettings,
    likert_item,
    questionnaire_for,
    validate_answers,
)

CONDITIONS = ("hand-drawing", "mouse-drawing")
PAPER = QuestionnaireSettings(conditions=CONDITIONS)
FULL = QuestionnaireSettings(
    scale="nasa",
    weighted=True,
    likert_items=(BUILTIN_LIKERT["intuitiveness"], likert_item("fun", "Flying was fun.")),
    conditions=CONDITIONS,
)


def _full_questionnaire() -> dict[str, Any]:
    return questionnaire_for(FULL, "hand-drawing", is_last=True, pairs_done=False)


def _good_full_answers() -> dict[str, Any]:
    return {
        "tlx": dict.fromkeys(TLX_SUBSCALES, 35),
        "tlx_pairs": {f"{a}|{b}": a for a, b in TLX_PAIR_LIST},
        "likert": {"intuitiveness": 2, "fun": 6},
        "preference": "mouse-drawing",
        "comments": "fine",
    }


def test_the_paper_questionnaire_has_its_seven_items_on_the_7_point_scale() -> None:
    q = questionnaire_for(PAPER, "hand-drawing", is_last=False, pairs_done=False)
    assert [(i["questionnaire"], i["id"]) for i in q["items"]] == [
        *(("tlx", s) for s in ("mental", "physical", "temporal", "performance")),
        ("tlx", "effort"),
        ("tlx", "frustration"),
        ("likert", "intuitiveness"),
    ]
    assert {(i["min"], i["max"], i["step"]) for i in q["items"]} == {(1, 7, 1)}
    anchors = {i["id"]: (i["low"], i["high"]) for i in q["items"]}
    assert anchors["performance"] == ("Perfect", "Failure")
    assert anchors["intuitiveness"] == ("Intuitive", "Artificial")
    assert anchors["mental"] == ("Low", "High")
    assert q["items"][0]["text"].startswith("How much perceptual and mental activity")
    assert (q["pairs"], q["preference"], q["comments"]) == ([], None, True)
    assert json.loads(json.dumps(q)) == q


def test_nasa_scale_and_pairs_once_and_preference_after_the_last_condition() -> None:
    first = questionnaire_for(FULL, "hand-drawing", is_last=False, pairs_done=False)
    tlx = [i for i in first["items"] if i["questionnaire"] == "tlx"]
    assert {(i["min"], i["max"], i["step"]) for i in tlx} == {(0, 100, 5)}
    likert = [i for i in first["items"] if i["questionnaire"] == "likert"]
    assert {(i["min"], i["max"], i["step"]) for i in likert} == {(1, 7, 1)}
    assert len(first["pairs"]) == 15
    assert first["pairs"][:2] == [["mental", "physical"], ["mental", "temporal"]]
    assert first["pairs"][-1] == ["effort", "frustration"]
    assert all(len(set(p)) == 2 for p in first["pairs"])
    assert len({frozenset(p) for p in first["pairs"]}) == 15
    assert first["preference"] is None
    last = questionnaire_for(FULL, "mouse-drawing", is_last=True, pairs_done=True)
    assert last["pairs"] == []
    assert last["preference"] == list(CONDITIONS)
    one = QuestionnaireSettings(conditions=("hand-drawing",))
    assert questionnaire_for(one, "hand-drawing", True, False)["preference"] is None


def test_a_complete_answer_set_gives_exactly_its_rows() -> None:
    rows = validate_answers(_full_questionnaire(), _good_full_answers())
    assert rows[:6] == [AnswerRow("tlx", s, 35.0, None) for s in TLX_SUBSCALES]
    assert rows[6:21] == [AnswerRow("tlx_pairs", f"{a}|{b}", None, a) for a, b in TLX_PAIR_LIST]
    assert rows[21:] == [
        AnswerRow("likert", "intuitiveness", 2.0, None),
        AnswerRow("likert", "fun", 6.0, None),
        AnswerRow("preference", "prefer", None, "mouse-drawing"),
        AnswerRow("comments", "text", None, "fine"),
    ]


def test_blank_or_absent_comments_give_no_row() -> None:
    q = questionnaire_for(PAPER, "hand-drawing", False, False)
    answers: dict[str, Any] = {
        "tlx": dict.fromkeys(TLX_SUBSCALES, 4),
        "likert": {"intuitiveness": 1},
    }
    assert len(validate_answers(q, answers)) == 7
    assert len(validate_answers(q, {**answers, "comments": "  \n"})) == 7


def _without(answers: dict[str, Any], key: str, item: str | None = None) -> dict[str, Any]:
    changed: dict[str, Any] = json.loads(json.dumps(answers))
    if item is None:
        del changed[key]
    else:
        del changed[key][item]
    return changed


def _with(answers: dict[str, Any], key: str, item: str | None, value: Any) -> dict[str, Any]:
    changed: dict[str, Any] = json.loads(json.dumps(answers))
    if item is None:
        changed[key] = value
    else:
        changed[key][item] = value
    return changed


GOOD = _good_full_answers()
BAD_ANSWERS = [
    (_without(GOOD, "tlx", "effort"), r"answers\.tlx\.effort is missing: rate Effort from 0"),
    (_without(GOOD, "tlx"), r"answers\.tlx is missing"),
    (_without(GOOD, "likert", "fun"), r"answers\.likert\.fun is missing"),
    (
        _with(GOOD, "tlx", "mental", 105),
        r"answers\.tlx\.mental = 105 is out of range: answer 0\.\.100",
    ),
    (_with(GOOD, "tlx", "mental", -5), r"answers\.tlx\.mental = -5 is out of range"),
    (_with(GOOD, "likert", "fun", 8), r"answers\.likert\.fun = 8 is out of range: answer 1\.\.7"),
    (_with(GOOD, "tlx", "physical", 33), r"answers\.tlx\.physical = 33 is not on the scale"),
    (_with(GOOD, "likert", "fun", 2.5), r"answers\.likert\.fun = 2\.5 is not on the scale"),
    (_with(GOOD, "tlx", "mental", "50"), r"answers\.tlx\.mental must be a number .*'50'"),
    (_with(GOOD, "tlx", "mental", True), r"answers\.tlx\.mental must be a number .*bool"),
    (_with(GOOD, "tlx", "mental", None), r"answers\.tlx\.mental must be a number"),
    (_with(GOOD, "tlx", "boredom", 5), r"answers\.tlx\.boredom is not an item .* mental, physical"),
    (_with(GOOD, "likert", "mental", 5), r"answers\.likert\.mental is not an item"),
    (_with(GOOD, "tlx", None, [3, 4]), r"answers\.tlx must be an object .*list"),
    (_with(GOOD, "mood", None, 3), r"answers\.mood is not asked here: .*tlx, tlx_pairs"),
    (_without(GOOD, "tlx_pairs", "mental|physical"), r"tlx_pairs\.mental\|physical is missing"),
    (
        _with(GOOD, "tlx_pairs", "mental|physical", "effort"),
        r"tlx_pairs\.mental\|physical = 'effort' is not one of the pair: choose mental or physical",
    ),
    (
        _with(GOOD, "tlx_pairs", "physical|mental", "mental"),
        r"physical\|mental is not one of the 15",
    ),
    (_without(GOOD, "preference"), r"answers\.preference is missing: choose one of hand-drawing"),
    (_with(GOOD, "preference", None, "joystick"), r"answers\.preference = 'joystick' is not a"),
    (_with(GOOD, "comments", None, "x" * (MAX_TEXT_CHARS + 1)), r"answers\.comments is 2001 char"),
    (_with(GOOD, "comments", None, 7), r"answers\.comments must be text"),
]


@pytest.mark.parametrize(("answers", "message"), BAD_ANSWERS)
def test_every_bad_answer_is_refused_with_one_line_naming_it(
    answers: dict[str, Any], message: str
) -> None:
    with pytest.raises(InputDataError, match=message) as info:
        validate_answers(_full_questionnaire(), answers)
    assert "\n" not in str(info.value)


def test_answers_to_questions_not_asked_are_refused() -> None:
    q = questionnaire_for(PAPER, "hand-drawing", is_last=False, pairs_done=False)
    answers = {"tlx": dict.fromkeys(TLX_SUBSCALES, 4), "likert": {"intuitiveness": 1}}
    with pytest.raises(InputDataError, match=r"answers\.tlx_pairs is not asked here"):
        validate_answers(q, {**answers, "tlx_pairs": {}})
    with pytest.raises(InputDataError, match=r"answers\.preference is not asked here"):
        validate_answers(q, {**answers, "preference": "hand-drawing"})
    with pytest.raises(InputDataError, match="answers must be an object"):
        validate_answers(q, [1, 2])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: QuestionnaireSettings(scale="likert5"), "scale 'likert5' is unknown"),
        (lambda: likert_item("calmness"), "'calmness', which is not a built-in item"),
        (lambda: likert_item("effort", "x"), "'effort' is a TLX subscale"),
        (lambda: likert_item("Fun!", "x"), "item id 'Fun!' is not valid"),
        (lambda: likert_item("fun", ""), "text must be text of 1 to"),
        (
            lambda: QuestionnaireSettings(likert_items=(BUILTIN_LIKERT["intuitiveness"],) * 2),
            "items intuitiveness are asked twice",
        ),
        (lambda: QuestionnaireSettings(conditions=("a", "a")), "conditions repeat an id"),
    ],
)
def test_bad_settings_are_refused(make: Any, message: str) -> None:
    with pytest.raises(InputDataError, match=message):
        make()


def test_a_condition_outside_the_study_is_refused() -> None:
    with pytest.raises(InputDataError, match="condition 'joystick' is not in the study"):
        questionnaire_for(PAPER, "joystick", is_last=True, pairs_done=False)


@st.composite
def answered(draw: st.DrawFn) -> tuple[dict[str, Any], dict[str, Any], list[AnswerRow]]:
    """A questionnaire, a complete valid answer set to it, and the rows expected of it."""
    n_conditions = draw(st.integers(1, 3))
    conditions = tuple(f"c{k}" for k in range(n_conditions))
    extra = draw(st.lists(st.sampled_from(["fun", "calm", "safe"]), unique=True, max_size=3))
    settings = QuestionnaireSettings(
        scale=draw(st.sampled_from(["likert7", "nasa"])),
        weighted=draw(st.booleans()),
        likert_items=(
            BUILTIN_LIKERT["intuitiveness"],
            *(likert_item(i, f"{i} statement") for i in extra),
        ),
        preference=draw(st.booleans()),
        conditions=conditions,
    )
    q = questionnaire_for(
        settings, draw(st.sampled_from(conditions)), draw(st.booleans()), draw(st.booleans())
    )
    answers: dict[str, Any] = {}
    rows: list[AnswerRow] = []
    for key in ("tlx", "tlx_pairs", "likert"):
        for a, b in q["pairs"] if key == "tlx_pairs" else []:
            chosen = draw(st.sampled_from([a, b]))
            answers.setdefault(key, {})[f"{a}|{b}"] = chosen
            rows.append(AnswerRow(key, f"{a}|{b}", None, chosen))
        for item in (i for i in q["items"] if i["questionnaire"] == key):
            step = draw(st.integers(0, (item["max"] - item["min"]) // item["step"]))
            value = item["min"] + step * item["step"]
            as_float = draw(st.booleans())
            answers.setdefault(key, {})[item["id"]] = float(value) if as_float else value
            rows.append(AnswerRow(key, item["id"], float(value), None))
    if q["preference"]:
        answers["preference"] = draw(st.sampled_from(q["preference"]))
        rows.append(AnswerRow("preference", "prefer", None, answers["preference"]))
    comment = draw(st.text(max_size=MAX_TEXT_CHARS) | st.none())
    if comment is not None:
        answers["comments"] = comment
        if comment.strip():
            rows.append(AnswerRow("comments", "text", None, comment))
    return q, dict(reversed(list(answers.items()))), rows


@given(answered())
def test_any_complete_valid_answer_set_gives_exactly_the_right_rows(
    case: tuple[dict[str, Any], dict[str, Any], list[AnswerRow]],
) -> None:
    q, answers, expected = case
    assert validate_answers(q, answers) == expected
    assert validate_answers(json.loads(json.dumps(q)), json.loads(json.dumps(answers))) == expected


@given(answered(), st.data())
def test_dropping_any_required_answer_is_refused_naming_it(
    case: tuple[dict[str, Any], dict[str, Any], list[AnswerRow]], data: st.DataObject
) -> None:
    q, answers, expected = case
    required = [r for r in expected if r.questionnaire != "comments"]
    row = data.draw(st.sampled_from(required))
    if row.questionnaire == "preference":
        del answers["preference"]
        where = "answers.preference"
    else:
        del answers[row.questionnaire][row.item]
        where = f"answers.{row.questionnaire}.{row.item}"
    with pytest.raises(InputDataError, match=f"^{where.replace('|', '[|]')} is missing"):
        validate_answers(q, answers)


@given(st.sampled_from(sorted(SCALES)), st.floats(-200, 200) | st.integers(-200, 200))
def test_a_rating_is_accepted_exactly_when_it_lies_on_the_scale(
    scale_id: str, value: float
) -> None:
    scale = SCALES[scale_id]
    nearest = min(
        range(scale.low_value, scale.high_value + 1, scale.step), key=lambda v: abs(v - value)
    )
    in_range = scale.low_value <= value <= scale.high_value
    if in_range and abs(value - nearest) <= 1e-9 * scale.step:
        assert scale.check(value, "answers.tlx.mental") == float(nearest)
    else:
        with pytest.raises(
            InputDataError, match=r"^answers\.tlx\.mental = .* (out of range|not on)"
        ):
            scale.check(value, "answers.tlx.mental")
