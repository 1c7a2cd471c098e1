"""The study actions of the operator page: their shape, and their refusal outside study mode."""

from __future__ import annotations

import json
from typing import Any

import pytest
from websockets.sync.client import connect

from swarmpaint.errors import InputDataError
from swarmpaint.ui.protocol import (
    MAX_STUDY_ENTRIES,
    MAX_STUDY_TEXT_CHARS,
    STUDY_ACTION_TYPES,
    read_message,
    reply_to,
    validate_action,
)
from swarmpaint.ui.server import OperatorServer

ANSWERS = {
    "tlx": {"mental": 3, "physical": 4.0},
    "tlx_pairs": {"mental|physical": "mental"},
    "likert": {"intuitiveness": 2},
    "preference": "hand-drawing",
    "comments": "",
}


def _answers_action(**changes: Any) -> dict[str, Any]:
    return {"type": "study_answers", "condition": "hand-drawing", "answers": ANSWERS, **changes}


def test_study_answers_keep_condition_and_answers_with_numbers_as_floats() -> None:
    action = validate_action({**_answers_action(), "junk": 1})
    assert action == {"type": "study_answers", "condition": "hand-drawing", "answers": ANSWERS}
    assert all(type(v) is float for v in action["answers"]["tlx"].values())
    assert validate_action({"type": "study_next", "x": 1}) == {"type": "study_next"}


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"condition": None}, "study_answers.condition must be non-empty text"),
        ({"condition": ""}, "study_answers.condition must be non-empty text"),
        ({"condition": "c" * (MAX_STUDY_TEXT_CHARS + 1)}, "2001 characters long"),
        ({"answers": None}, "study_answers.answers must be an object"),
        ({"answers": [1]}, "study_answers.answers must be an object"),
        ({"answers": {"tlx": 3}}, "study_answers.answers.tlx must be text or an object"),
        ({"answers": {"tlx": {"mental": True}}}, "answers.tlx.mental must be a number or text"),
        ({"answers": {"tlx": {"mental": None}}}, "answers.tlx.mental must be a number or text"),
        ({"answers": {"tlx": {"mental": [1]}}}, "answers.tlx.mental must be a number or text"),
        ({"answers": {"tlx": {"mental": float("nan")}}}, "answers.tlx.mental must be a finite"),
        ({"answers": {"tlx": {"": 1}}}, "answers.tlx key must be non-empty text"),
        ({"answers": {"comments": "x" * 2001}}, "answers.comments is 2001 characters long"),
        ({"answers": {"comments": "cut \ud83d"}}, "answers.comments holds half of a character"),
        ({"answers": {"tlx": {"m\udc00": 1}}}, "answers.tlx key holds half of a character"),
        ({"condition": "c\ud800"}, "condition holds half of a character"),
        (
            {"answers": {"tlx": {f"i{k}": 1 for k in range(MAX_STUDY_ENTRIES + 1)}}},
            "answers.tlx holds 65 entries",
        ),
    ],
)
def test_malformed_study_answers_are_refused_naming_the_field(
    change: dict[str, Any], needle: str
) -> None:
    with pytest.raises(InputDataError, match=needle.replace(".", r"\.")):
        validate_action(_answers_action(**change))


def test_study_actions_are_refused_unless_a_study_runs() -> None:
    for kind in STUDY_ACTION_TYPES:
        text = json.dumps(_answers_action(type=kind))
        reply, action = reply_to(text, None)
        assert action is None
        assert reply == {
            "type": "action_result",
            "ok": False,
            "reason": f"no study is running: {kind} is accepted only in study mode "
            "(swarmpaint study run)",
        }
        reply, action = reply_to(text, None, study_running=True)
        assert reply == {"type": "action_result", "ok": True, "action": kind}
        assert action is not None
        assert action["type"] == kind
    assert reply_to('{"type": "land"}', None)[0] == {
        "type": "action_result",
        "ok": True,
        "action": "land",
    }


def test_the_server_accepts_study_actions_only_while_its_snapshots_carry_a_study() -> None:
    with OperatorServer(port=0) as server:
        server.publish({"t_s": 0.0, "study": None})
        with connect(f"ws://127.0.0.1:{server.port}/ws", proxy=None, open_timeout=5) as ws:

            def result(message: dict[str, Any]) -> dict[str, Any]:
                ws.send(json.dumps(message))
                while True:
                    reply: dict[str, Any] = read_message(ws.recv(timeout=10))
                    if reply.get("type") == "action_result":
                        return reply

            assert result({"type": "study_next"})["ok"] is False
            assert server.actions() == []
            server.publish({"t_s": 0.1, "study": {"state": "ready"}})
            assert result({"type": "study_next"})["ok"] is True
            assert result(_answers_action())["ok"] is True
            assert server.actions() == [
                {"type": "study_next"},
                {"type": "study_answers", "condition": "hand-drawing", "answers": ANSWERS},
            ]
            server.publish({"t_s": 0.2, "study": None})
            refused = result({"type": "study_next"})
            assert refused["ok"] is False
            assert "no study is running" in refused["reason"]
            assert server.actions() == []


def test_a_cut_emoji_in_the_comments_is_refused_over_the_wire_not_stored() -> None:
    # A browser's JSON.stringify sends half an emoji as the escape \ud83d; SQLite cannot store it.
    text = json.dumps(_answers_action(answers={**ANSWERS, "comments": "great \ud83d"}))
    assert "\\ud83d" in text
    reply, action = reply_to(text, None, study_running=True)
    assert action is None
    assert reply is not None
    assert reply["ok"] is False
    assert "study_answers.answers.comments holds half of a character" in reply["reason"]
