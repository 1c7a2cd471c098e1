"""The user-study screen in Chromium: the study bar, the pattern drawn, the questionnaire filled.

A real :class:`OperatorServer` serves the real page; the test stands in for the study run at the
lowest layer: it publishes snapshots with a ``study`` block, drains the server's actions and
checks the answers with :func:`validate_answers`, as the run does, publishing the refusal as the
study's ``message`` when they are wrong. The questionnaire is filled with the keyboard and
the mouse. Every wait is on a page condition. Screenshots go to ``artifacts/study-*.png``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.errors import InputDataError
from swarmpaint.experiments.tracing_model import TraceShape, shape_polyline
from swarmpaint.study.questionnaires import (
    TLX_PAIR_LIST,
    TLX_SUBSCALES,
    AnswerRow,
    QuestionnaireSettings,
    questionnaire_for,
    validate_answers,
)
from swarmpaint.ui.server import OperatorServer

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ZONE_M = 2.0
CENTER_M = np.array([0.0, 0.0, 1.0])
SQUARE_M = shape_polyline(TraceShape.SQUARE, 1.0, CENTER_M)
CONDITIONS = ("hand-drawing", "mouse-drawing")


def _screen_px(point_m: np.ndarray) -> tuple[int, int]:
    """Where the camera view draws a world point: the inverse of Eq. 1 at a 2 m zone."""
    return (
        round((point_m[0] / ZONE_M + 0.5) * 640),
        round((1.0 - point_m[2] / ZONE_M) * 480),
    )


def _hand_trace(polyline_m: np.ndarray, n: int = 240) -> np.ndarray:
    """A wavy trace ``(n, 3)`` along ``polyline_m``, as a hand would draw it (for the screenshot)."""
    arc_m = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(polyline_m, axis=0), axis=1))]
    s_m = np.linspace(0.0, arc_m[-1], n)
    trace = np.column_stack([np.interp(s_m, arc_m, polyline_m[:, k]) for k in range(3)])
    trace[:, 0] += 0.025 * np.sin(7.0 * s_m)
    trace[:, 2] += 0.02 * np.cos(5.0 * s_m)
    return trace


class StudyRun:
    """The study run's side of the page at the lowest layer: snapshots out, actions in."""

    def __init__(self, server: OperatorServer) -> None:
        self.server = server
        self.t_s = 0.0
        self.actions: list[dict[str, Any]] = []

    def publish(self, study: dict[str, Any] | None, **extra: Any) -> None:
        self.t_s += 0.1
        self.server.publish(
            {
                "t_s": self.t_s,
                "mode": "draw" if study else "landed",
                "phase": "landed",
                "camera": {"width_px": 640, "height_px": 480, "image_jpeg_b64": None, "hands": []},
                "drones": {"positions_m": np.zeros((3, 3)), "airborne": [False] * 3},
                "status": {"airborne": 0, "n_drones": 3, "warnings": []},
                "zone": {"size_m": [ZONE_M] * 3},
                "study": study,
                **extra,
            }
        )

    def drain(self) -> list[dict[str, Any]]:
        got = self.server.actions()
        self.actions += got
        return got


def _study(state: str, **changes: Any) -> dict[str, Any]:
    return {
        "participant": "P07",
        "condition": "hand-drawing",
        "input": "hand",
        "task": "tracing",
        "item": "square",
        "trial": 3,
        "trials": 15,
        "state": state,
        "message": "trace the square with your finger (one), pen up (two), fly (okay)",
        "pattern_m": SQUARE_M,
        "targets_m": None,
        "last_score": {"mean_error_m": 0.031, "max_error_m": 0.072, "rmse_m": 0.038, "time_s": 9.4},
        "questionnaire": None,
        **changes,
    }


@pytest.fixture
def run() -> Iterator[StudyRun]:
    with OperatorServer(port=0) as server:
        yield StudyRun(server)


def _wait_result(page: Any, action: str, count: int = 1) -> None:
    page.wait_for_function(
        "([a, n]) => window.swarmpaint.results.filter((r) => r.action === a).length >= n",
        arg=[action, count],
    )


def _emergency_uncovered(page: Any) -> bool:
    box = page.locator("#btn-emergency").bounding_box()
    size = page.viewport_size
    inside = box["y"] >= 0 and box["y"] + box["height"] <= size["height"]
    hit: bool = page.evaluate(
        "([x, y]) => document.elementFromPoint(x, y)?.closest('#btn-emergency') !== null",
        [box["x"] + box["width"] / 2, box["y"] + box["height"] / 2],
    )
    return inside and hit


def test_the_tracing_pattern_and_targets_are_drawn_and_start_trial_is_sent(
    page: Any, run: StudyRun, artifacts_dir: Path
) -> None:
    run.publish(_study("ready"))
    page.goto(run.server.url)
    page.wait_for_function("window.swarmpaint.study.state === 'ready'")
    page.wait_for_function("document.querySelector('#camera').dataset.patternPoints === '5'")
    assert page.locator("#study-participant").inner_text() == "P07"
    assert page.locator("#study-trial").inner_text() == "3 / 15"
    assert page.locator("#study-task").inner_text() == "tracing · square"
    assert page.locator("#study-score").inner_text() == (
        "last: mean 3.1 cm · max 7.2 cm · RMSE 3.8 cm · time 9.4 s"
    )
    top_edge = _screen_px((SQUARE_M[0] + SQUARE_M[1]) / 2)
    right_edge = _screen_px((SQUARE_M[1] + SQUARE_M[2]) / 2)
    colours = page.evaluate(
        "(points) => points.map(([x, y]) => Array.from("
        "document.querySelector('#camera').getContext('2d').getImageData(x, y, 1, 1).data))",
        [top_edge, right_edge, _screen_px(CENTER_M)],
    )
    for r, g, b, _ in colours[:2]:
        assert (r > 200, g < 110, b < 110) == (True, True, True), f"{r, g, b} is not red"
    assert colours[2][0] < 100, "the square's centre is painted red"
    page.wait_for_function("window.swarmpaint.studyScene().patternSegments === 4")

    page.locator("#btn-study-next").click()
    _wait_result(page, "study_next")
    page.keyboard.press("n")
    _wait_result(page, "study_next", 2)
    assert run.drain() == [{"type": "study_next"}] * 2

    run.publish(_study("running"), path={"processed_m": _hand_trace(SQUARE_M)})
    page.wait_for_function("window.swarmpaint.study.state === 'running'")
    assert page.locator("#btn-study-next").is_hidden()
    page.wait_for_function("window.swarmpaint.frames > 10")
    page.screenshot(path=str(artifacts_dir / "study-tracing.png"))

    targets_m = [[-0.5, 0.3, 0.0], [0.0, -0.2, 0.0], [0.5, 0.3, 0.0]]
    run.publish(
        _study(
            "ready",
            task="targeting",
            item="triangle",
            message="place the triangle formation on the targets, then thumbs up",
            pattern_m=None,
            targets_m=targets_m,
        )
    )
    page.wait_for_function("window.swarmpaint.studyScene().targets.length === 3")
    drawn = page.evaluate("window.swarmpaint.studyScene()")
    np.testing.assert_allclose(drawn["targets"], np.array(targets_m)[:, :2], atol=1e-6)
    assert drawn["patternSegments"] == 0
    assert page.locator("#camera").get_attribute("data-pattern-points") == "0"
    page.wait_for_function("window.swarmpaint.frames > 10")
    page.screenshot(path=str(artifacts_dir / "study-targeting.png"))


def _rows_of(answers: dict[str, Any], questionnaire: dict[str, Any]) -> list[AnswerRow]:
    return validate_answers(questionnaire, answers)


def test_the_questionnaire_is_filled_by_keyboard_and_mouse_and_checked(
    page: Any, run: StudyRun, artifacts_dir: Path
) -> None:
    settings = QuestionnaireSettings(weighted=True, conditions=CONDITIONS)
    q = questionnaire_for(settings, "mouse-drawing", is_last=True, pairs_done=False)
    run.publish(_study("questionnaire", condition="mouse-drawing", questionnaire=q, message=""))
    page.goto(run.server.url)
    page.wait_for_function("!document.querySelector('#study-q').hidden")
    assert _emergency_uncovered(page)

    # Keyboard: the form opens with focus on the first row; arrows choose, Tab moves on, Space
    # picks (and does not emergency-land: keys in the form stay in the form).
    page.keyboard.press("ArrowRight")
    page.keyboard.press("ArrowRight")
    page.keyboard.press("Tab")
    page.keyboard.press("Space")
    # Mouse: every other rating but frustration, every pair, the preference, the comments.
    ratings = {"temporal": 5, "performance": 2, "effort": 7}
    for item, value in ratings.items():
        page.locator(f"fieldset[name='tlx.{item}'] label:has(input[value='{value}'])").click()
    page.locator("fieldset[name='likert.intuitiveness'] label:has(input[value='1'])").click()
    chosen = {f"{a}|{b}": (a if k % 3 else b) for k, (a, b) in enumerate(TLX_PAIR_LIST)}
    for pair, subscale in chosen.items():
        page.locator(f"label:has(input[name='tlx_pairs.{pair}'][value='{subscale}'])").click()
    page.locator("label:has(input[name='preference'][value='hand-drawing'])").click()
    page.locator("textarea[name=comments]").fill("The mouse felt easier.")
    page.locator("#btn-study-submit").click()
    _wait_result(page, "study_answers")
    assert "emergency_land" not in page.evaluate("window.swarmpaint.sent")

    (first,) = run.drain()
    with pytest.raises(InputDataError, match=r"answers\.tlx\.frustration is missing") as refused:
        _rows_of(first["answers"], q)
    run.publish(
        _study(
            "questionnaire",
            condition="mouse-drawing",
            questionnaire=q,
            message=str(refused.value),
        )
    )
    page.wait_for_function(
        "document.querySelector('#study-q-message').textContent.includes('frustration is missing')"
    )
    assert page.locator(".q-flag").get_attribute("name") == "tlx.frustration"
    page.evaluate("document.querySelector('#study-q').scrollTo(0, 0)")
    page.wait_for_function("window.swarmpaint.frames > 5")
    page.screenshot(path=str(artifacts_dir / "study-questionnaire.png"))
    assert page.locator("fieldset[name='tlx.mental'] input:checked").get_attribute("value") == "3"

    page.locator("fieldset[name='tlx.frustration'] label:has(input[value='4'])").click()
    page.locator("#btn-study-submit").click()
    _wait_result(page, "study_answers", 2)
    (second,) = run.drain()
    expected_tlx = {"mental": 3.0, "physical": 1.0, **ratings, "frustration": 4.0}
    assert second == {
        "type": "study_answers",
        "condition": "mouse-drawing",
        "answers": {
            "tlx": expected_tlx,
            "tlx_pairs": chosen,
            "likert": {"intuitiveness": 1.0},
            "preference": "hand-drawing",
            "comments": "The mouse felt easier.",
        },
    }
    rows = _rows_of(second["answers"], q)
    assert rows[:6] == [AnswerRow("tlx", s, float(expected_tlx[s]), None) for s in TLX_SUBSCALES]
    assert rows[6:21] == [AnswerRow("tlx_pairs", p, None, c) for p, c in chosen.items()]
    assert rows[21:] == [
        AnswerRow("likert", "intuitiveness", 1.0, None),
        AnswerRow("preference", "prefer", None, "hand-drawing"),
        AnswerRow("comments", "text", None, "The mouse felt easier."),
    ]

    # A refusal by the server itself (a malformed action) shows inline too.
    page.evaluate("window.swarmpaint.send({type: 'study_answers', condition: '', answers: {}})")
    page.wait_for_function(
        "document.querySelector('#study-q-error').textContent"
        ".includes('study_answers.condition must be non-empty text')"
    )
    page.locator("fieldset[name='tlx.effort'] label:has(input[value='6'])").click()
    assert page.locator("#study-q-error").is_hidden(), "the refusal outlived the change"
    for size in ((390, 844), (1024, 600)):
        page.set_viewport_size({"width": size[0], "height": size[1]})
        page.wait_for_function("window.swarmpaint.frames > 5")
        assert _emergency_uncovered(page), f"EMERGENCY LAND covered at {size}"
        page.screenshot(path=str(artifacts_dir / f"study-questionnaire-{size[0]}x{size[1]}.png"))
    page.locator("#btn-emergency").click()
    _wait_result(page, "emergency_land")

    run.publish(None)
    page.wait_for_function("document.querySelector('#study').hidden")
    assert page.locator("#study-q").is_hidden()
    page.evaluate("window.swarmpaint.send({type: 'study_next'})")
    page.wait_for_function(
        "window.swarmpaint.results.some((r) => !r.ok && r.reason.startsWith('no study is running'))"
    )


def test_the_nasa_scale_is_a_slider_answered_only_once_moved(page: Any, run: StudyRun) -> None:
    settings = QuestionnaireSettings(scale="nasa", conditions=CONDITIONS)
    q = questionnaire_for(settings, "hand-drawing", is_last=False, pairs_done=False)
    run.publish(_study("questionnaire", questionnaire=q))
    page.goto(run.server.url)
    page.wait_for_function("!document.querySelector('#study-q').hidden")
    assert page.locator("input[type=range]").count() == 6
    page.locator("input[name='tlx.mental']").focus()
    page.keyboard.press("Home")
    for _ in range(3):
        page.keyboard.press("ArrowRight")
    page.keyboard.press("Tab")
    page.keyboard.press("End")
    box = page.locator("input[name='tlx.temporal']").bounding_box()
    page.mouse.click(box["x"] + 0.75 * box["width"], box["y"] + box["height"] / 2)
    temporal = float(page.locator("input[name='tlx.temporal']").input_value())
    assert page.locator("fieldset[name='tlx.temporal'] output").inner_text() == f"{temporal:g}"
    page.locator("#btn-study-submit").click()
    _wait_result(page, "study_answers")
    (action,) = run.drain()
    assert action["answers"]["tlx"] == {"mental": 15.0, "physical": 100.0, "temporal": temporal}
    assert 60 <= temporal <= 90
    with pytest.raises(InputDataError, match=r"answers\.tlx\.performance is missing: rate"):
        validate_answers(q, action["answers"])
