"""The Calibrate button on the operator screen: Chromium on the real run loop, and its action.

The page's Calibrate button sends the ``calibrate`` action over the WebSocket; the run loop
(:class:`~swarmpaint.app.runtime.Runtime`, on the wall clock, fed synthetic hand frames) starts
the calibration and the page shows its panel with the first gesture to show; Cancel ends it.
Hostile ``calibrate`` payloads get an error reply like every other action.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_ui_layout import VIEWPORTS, _inside, busy_snapshot
from test_ui_messages import _reply, _still_works
from websockets.sync.client import ClientConnection, connect

from swarmpaint.config import Config
from swarmpaint.ui.protocol import MAX_REASON_CHARS, parse_action
from swarmpaint.ui.server import OperatorServer

runtime = pytest.importorskip("swarmpaint.app.runtime")


@pytest.fixture(scope="module")
def server() -> Iterator[OperatorServer]:
    with OperatorServer(port=0) as running:
        yield running


@pytest.fixture
def ws(server: OperatorServer) -> Iterator[ClientConnection]:
    server.actions()
    with connect(f"ws://127.0.0.1:{server.port}/ws", proxy=None, open_timeout=5) as client:
        yield client


ALL_EIGHT = ["one", "two", "three", "four", "five", "okay", "rock", "thumbs_up"]
HOSTILE = [
    ({"gestures": "one,two"}, "give 1 to 8"),
    ({"gestures": []}, "give 1 to 8"),
    ({"gestures": [*ALL_EIGHT, "one"]}, "give 1 to 8"),
    ({"gestures": ["none"]}, "not a command gesture"),
    ({"gestures": [1, 2]}, "not a command gesture"),
    ({"gestures": [["one"]]}, "not a command gesture"),
    ({"gestures": [None]}, "not a command gesture"),
    ({"gestures": ["x" * 10_000]}, "not a command gesture"),
    ({"gestures": ["two", "two"]}, "named twice"),
    ({"gestures": {"one": True}}, "give 1 to 8"),
]


@pytest.mark.parametrize(("extra", "needle"), HOSTILE, ids=[n for _, n in HOSTILE])
def test_hostile_calibrate_actions_get_an_error_reply(
    ws: ClientConnection, server: OperatorServer, extra: dict[str, Any], needle: str
) -> None:
    ws.send(json.dumps({"type": "calibrate", **extra}))
    reply = _reply(ws)
    assert reply["ok"] is False
    assert needle in reply["reason"]
    assert reply["reason"].startswith("calibrate.gestures: ")
    assert len(reply["reason"]) <= MAX_REASON_CHARS
    assert server.actions() == []
    _still_works(ws, server)


def test_calibrate_actions_are_normalized(ws: ClientConnection, server: OperatorServer) -> None:
    ws.send(json.dumps({"type": "calibrate", "gestures": [" Thumbs_Up", "one"], "junk": 1}))
    assert _reply(ws) == {"type": "action_result", "ok": True, "action": "calibrate"}
    ws.send(json.dumps({"type": "calibrate"}))
    assert _reply(ws)["ok"] is True
    ws.send(json.dumps({"type": "cancel_calibration", "gestures": "junk"}))
    assert _reply(ws)["ok"] is True
    assert server.actions() == [
        {"type": "calibrate", "gestures": ["thumbs_up", "one"]},
        {"type": "calibrate", "gestures": ALL_EIGHT},
        {"type": "cancel_calibration"},
    ]
    assert parse_action('{"type": "calibrate", "gestures": null}')["gestures"] == ALL_EIGHT


def _hand_frames(seconds_s: float) -> list[Any]:
    """A synthetic "one" hand in view at 15 fps (the page shows "hand seen")."""
    from swarmpaint.gestures.synthetic import pose_landmarks
    from swarmpaint.gestures.types import Gesture
    from swarmpaint.perception.types import Frame, Handedness, HandObservation

    lm = pose_landmarks(Gesture.ONE, (320.0, 240.0), 110.0, seed=3)
    return [
        Frame(t, (HandObservation(lm, Handedness.RIGHT, 640, 480, t),))
        for t in np.arange(0.0, seconds_s, 1 / 15).tolist()
    ]


@contextmanager
def live_loop(tmp_path: Path) -> Iterator[OperatorServer]:
    """Server + run loop on the wall clock (a calibration step lasts seconds), in a thread."""
    from swarmpaint.app.operator_runs import make_fleet
    from swarmpaint.gestures.classifier import load_default
    from swarmpaint.vehicles.clock import WallClock

    cfg = Config().replace("gestures", calibration_out=str(tmp_path / "me.npz"))
    stop = threading.Event()
    failures: list[BaseException] = []
    with OperatorServer(port=0) as server, make_fleet(cfg) as fleet:
        loop = runtime.Runtime(
            cfg,
            fleet,
            runtime.ScheduledFrames(_hand_frames(600.0)),
            WallClock(),
            model=load_default(),
            publisher=server,
        )

        def run() -> None:
            try:
                loop.run(until=lambda _: stop.is_set())
            except BaseException as exc:
                failures.append(exc)

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        try:
            yield server
        finally:
            stop.set()
            thread.join(10)
    assert failures == [], f"runtime failed: {failures}"
    assert not (tmp_path / "me.npz").exists()


@pytest.mark.browser
def test_calibrate_shows_the_first_gesture_and_cancel_ends_it(
    browser: Any, tmp_path: Path, artifacts_dir: Path
) -> None:
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.set_default_timeout(40_000)
    try:
        with live_loop(tmp_path) as server:
            page.goto(server.url)
            page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots > 2")
            assert page.locator("#calib").is_hidden()
            page.locator("#btn-calibrate").click()
            page.wait_for_function("window.swarmpaint.calibrationSeen.length > 0")
            assert page.evaluate("window.swarmpaint.calibrationSeen[0]") == "one"
            page.wait_for_function(
                "document.querySelector('#calib-hand').textContent === 'hand seen'"
            )
            assert page.locator("#calib").is_visible()
            assert page.locator("#calib-desc").inner_text() != ""
            box = page.locator("#btn-emergency").bounding_box()
            assert box is not None
            assert _inside(box, 1366, 768)
            page.screenshot(path=str(artifacts_dir / "ui_calibration_1366x768.png"))
            # keyboard reachable: focus went to Cancel; Enter presses it
            assert page.evaluate("document.activeElement.id") == "btn-calib-cancel"
            page.keyboard.press("Enter")
            page.wait_for_function("window.swarmpaint.lastSnapshot.calibration === null")
            page.wait_for_function("document.querySelector('#calib').hidden")
            assert (
                page.locator("#toast").inner_text()
                == "calibration cancelled: the model is unchanged"
            )
            assert page.evaluate("window.swarmpaint.lastSnapshot.mode") == "landed"
    finally:
        context.close()
    assert errors == []


def _finished_snapshot() -> dict[str, Any]:
    table = [
        {"gesture": g, "hands": 30, "before": b, "after": a}
        for g, b, a in [
            ("one", 0.667, 1.0),
            ("two", 1.0, 1.0),
            ("three", 1.0, 1.0),
            ("four", 1.0, 1.0),
            ("five", 1.0, 1.0),
            ("okay", 0.933, 1.0),
            ("rock", 0.9, 0.967),
            ("thumbs_up", 1.0, 1.0),
            ("none", 1.0, 1.0),
        ]
    ]
    path = "swarmpaint-personal-model.npz"
    calibration = {
        "stage": "accepted",
        "gestures": [r["gesture"] for r in table],
        "accepted": True,
        "reason": "no gesture worse, +5.0 points on average",
        "table": table,
        "saved_to": path,
        "message": f"calibration accepted: ...; personal model saved to {path}",
        "missing": [],
    }
    return {**busy_snapshot(), "mode": "landed", "phase": "landed", "calibration": calibration}


@pytest.mark.browser
@pytest.mark.parametrize(("width", "height", "mobile"), VIEWPORTS, ids=lambda v: str(v))
def test_the_calibration_result_keeps_the_emergency_button_in_view(
    browser: Any, width: int, height: int, mobile: bool, artifacts_dir: Path
) -> None:
    context = browser.new_context(
        viewport={"width": width, "height": height}, is_mobile=mobile, has_touch=mobile
    )
    page = context.new_page()
    try:
        with OperatorServer(port=0) as server:
            server.publish(_finished_snapshot())
            page.goto(server.url)
            page.wait_for_function(
                "document.querySelectorAll('#calib-table tbody tr').length === 9"
            )
            assert page.locator("#calib-verdict").inner_text() == "Calibration accepted"
            assert (
                "swarmpaint run --model swarmpaint-personal-model.npz"
                in page.locator("#calib-msg").inner_text()
            )
            box = page.locator("#btn-emergency").bounding_box()
            assert box is not None
            assert _inside(box, width, height), f"{box} outside {width} x {height}"
            assert page.evaluate("window.scrollY") == 0
            if (width, height) == (1366, 768):
                page.screenshot(path=str(artifacts_dir / "ui_calibration_result_1366x768.png"))
    finally:
        context.close()


RECORDING_THREE = {
    "stage": "recording",
    "phase": "hold",
    "gesture": "three",
    "way": "thumb + index + middle",
    "step": 4,
    "steps": 10,
    "left_s": 2.1,
    "step_progress": 0.3,
    "progress": 0.3,
    "hand_seen": True,
    "next": "four",
}
PROMPT = ("#calib-do", "#calib-gesture", "#calib-desc", "#calib-count", "#calib-bar", "#calib-hand")


def _overlap(a: dict[str, float], b: dict[str, float]) -> bool:
    return not (
        a["x"] + a["width"] <= b["x"]
        or b["x"] + b["width"] <= a["x"]
        or a["y"] + a["height"] <= b["y"]
        or b["y"] + b["height"] <= a["y"]
    )


@pytest.mark.browser
@pytest.mark.parametrize(("width", "height", "mobile"), VIEWPORTS, ids=lambda v: str(v))
def test_the_prompt_is_in_view_and_nothing_covers_it(
    browser: Any, server: OperatorServer, width: int, height: int, mobile: bool
) -> None:
    """At every screen size the whole prompt of a gesture is inside the calibration panel,
    without scrolling it, and the Cancel button covers none of it (a phone-wide camera view
    is too short for the button below the prompt)."""
    context = browser.new_context(
        viewport={"width": width, "height": height}, is_mobile=mobile, has_touch=mobile
    )
    page = context.new_page()
    try:
        page.goto(server.url)
        page.wait_for_function("window.swarmpaint.connected")
        server.publish({**busy_snapshot(), "calibration": RECORDING_THREE})
        page.wait_for_function("window.swarmpaint.calibrationSeen.includes('three')")
        assert (
            page.locator("#calib-desc").inner_text() == "three fingers up: thumb + index + middle"
        )
        panel = page.locator("#calib").bounding_box()
        cancel = page.locator("#btn-calib-cancel").bounding_box()
        assert panel is not None
        assert cancel is not None
        for part in PROMPT:
            box = page.locator(part).bounding_box()
            assert box is not None
            assert box["y"] >= panel["y"], part
            assert box["y"] + box["height"] <= panel["y"] + panel["height"] + 0.5, part
            assert not _overlap(box, cancel), f"Cancel covers {part} at {width} x {height}"
        assert _inside(cancel, width, height)
    finally:
        context.close()
