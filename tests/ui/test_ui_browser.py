"""Browser tests of the operator screen: Debian's Chromium driven by Playwright.

The page is served by a real :class:`OperatorServer` on a free port. A scripted swarm (a test
harness of the page, not of the flight code) publishes snapshots and answers the page's actions:
take off, land, emergency land, mouse paths. Every wait is on a page condition, never a sleep.
Screenshots go to ``artifacts/`` for people to look at.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.ui.server import OperatorServer

pytestmark = pytest.mark.browser

ZONE_M = np.array([2.0, 2.0, 2.0])
SCREEN_PX = np.array([640.0, 480.0])
GESTURE_MAP = [
    {"mode": "landed", "gesture": "thumbs_up", "command": "take_off", "hold_s": 1.0},
    {"mode": "hover", "gesture": "one", "command": "draw_mode", "hold_s": 0.5},
    {"mode": "hover", "gesture": "rock", "command": "formation_mode", "hold_s": 0.5},
    {"mode": "hover", "gesture": "thumbs_up", "command": "land", "hold_s": 1.5},
    {"mode": "draw", "gesture": "one", "command": "pen_down", "hold_s": 0.0},
    {"mode": "draw", "gesture": "two", "command": "pen_up", "hold_s": 0.0},
    {"mode": "draw", "gesture": "three", "command": "erase", "hold_s": 0.0},
    {"mode": "draw", "gesture": "okay", "command": "fly_path", "hold_s": 0.5},
    {"mode": "draw", "gesture": "thumbs_up", "command": "back", "hold_s": 0.5},
]


def _hand_px(center_px: np.ndarray, size_px: float, phase: float) -> list[list[float]]:
    """A plausible open hand (21 landmarks, image pixels) for drawing the skeleton."""
    wrist = center_px + np.array([0.0, 0.9 * size_px])
    angles = np.deg2rad([-50.0, -18.0, 0.0, 16.0, 34.0]) + 0.1 * math.sin(phase)
    lengths = np.array([0.8, 1.25, 1.35, 1.25, 1.0]) * size_px
    points = [wrist]
    for finger, (ang, length) in enumerate(zip(angles, lengths, strict=True)):
        base = wrist + np.array([0.35 * size_px * (finger - 2) * 0.6, -0.55 * size_px])
        if finger == 0:
            base = wrist + np.array([-0.35 * size_px, -0.25 * size_px])
        direction = np.array([math.sin(ang), -math.cos(ang)])
        points.extend(base + direction * length * f for f in (0.0, 0.4, 0.7, 1.0))
    rounded: list[list[float]] = np.asarray(points).round(1).tolist()
    return rounded


def _screen_to_world(points_px: np.ndarray) -> np.ndarray:
    """Eq. 1 with up-is-up at zero depth (the harness' stand-in for trajectory processing)."""
    x = ZONE_M[0] * (points_px[:, 0] / SCREEN_PX[0] - 0.5)
    z = ZONE_M[2] * (1.0 - points_px[:, 1] / SCREEN_PX[1])
    return np.column_stack([x, np.zeros_like(x), z])


class ScriptedSwarm:
    """Kinematic stand-in for session + fleet that answers the page's actions."""

    def __init__(self, server: OperatorServer, n_drones: int = 3) -> None:
        self.server = server
        offsets = np.linspace(-0.6, 0.6, n_drones)
        self.home_m = np.column_stack([offsets, np.zeros(n_drones), np.zeros(n_drones)])
        self.positions_m = self.home_m.copy()
        self.goals_m = self.home_m.copy()
        self.airborne = np.zeros(n_drones, dtype=bool)
        self.phase = "landed"
        self.mode = "landed"
        self.strokes_px: list[list[list[float]]] = []
        self.path_m = np.zeros((0, 3))
        self.path_index = 0
        self.events: list[str] = []
        self.received: list[dict[str, Any]] = []
        self.t_s = 0.0
        self.stop_event = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> ScriptedSwarm:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_event.set()
        self.thread.join(5)

    def _loop(self) -> None:
        while not self.stop_event.wait(1 / 30):
            self.tick(1 / 30)

    def tick(self, dt_s: float) -> None:
        for action in self.server.actions():
            self.received.append(action)
            self.handle(action)
        self.advance(dt_s)
        self.t_s += dt_s
        self.server.publish(self.snapshot())

    def handle(self, action: dict[str, Any]) -> None:
        kind = action["type"]
        self.events.append(kind)
        if kind == "emergency_land":
            self.phase, self.mode = "emergency", "landed"
            self.goals_m = self.positions_m * np.array([1.0, 1.0, 0.0])
            self.path_m = np.zeros((0, 3))
        elif kind == "take_off" and self.phase in ("landed", "emergency"):
            self.phase, self.mode = "taking_off", "hover"
            self.goals_m = self.home_m + np.array([0.0, 0.0, 1.0])
            self.airborne[:] = True
        elif kind == "land":
            self.phase, self.mode = "landing", "landed"
            self.goals_m = self.positions_m * np.array([1.0, 1.0, 0.0])
        elif kind == "mouse_path":
            points = np.asarray(action["points_px"])[:, :2]
            self.strokes_px = [points.tolist()]
            self.path_m = _screen_to_world(points)
            self.path_index = 0
            if self.airborne.any() and self.phase != "emergency":
                self.phase, self.mode = "following_path", "draw"
        elif kind == "clear_path":
            self.strokes_px, self.path_m = [], np.zeros((0, 3))

    def advance(self, dt_s: float) -> None:
        if self.phase == "following_path" and len(self.path_m):
            self.path_index = min(self.path_index + 1, len(self.path_m) - 1)
            offsets = (self.home_m - self.home_m.mean(axis=0)) * 0.5
            self.goals_m = self.path_m[self.path_index] + offsets
        step = self.goals_m - self.positions_m
        dist = np.linalg.norm(step, axis=1, keepdims=True)
        max_step = 1.0 * dt_s
        scale = np.minimum(1.0, max_step / np.maximum(dist, 1e-9))
        self.positions_m = self.positions_m + step * scale
        settled = bool(np.all(dist[:, 0] < 1e-3))
        if settled and self.phase in ("landing", "emergency"):
            self.airborne[:] = False
            self.phase = "landed"
        elif settled and self.phase == "taking_off":
            self.phase = "hovering"

    def snapshot(self) -> dict[str, Any]:
        separation = np.linalg.norm(self.positions_m[:, None] - self.positions_m[None], axis=2)
        separation[np.diag_indices(len(separation))] = np.inf
        center = np.array([320.0 + 120 * math.sin(self.t_s), 260.0])
        warnings = [] if self.airborne.any() else ["hand lost"]
        return {
            "t_s": self.t_s,
            "mode": self.mode,
            "phase": self.phase,
            "camera": {
                "width_px": 640,
                "height_px": 480,
                "image_jpeg_b64": None,
                "hands": [
                    {"landmarks_px": _hand_px(center, 60.0, self.t_s), "handedness": "right"}
                ],
            },
            "gesture": {"name": "five", "confidence": 0.93, "stable": "five", "held_s": 1.2},
            "pending": {"command": "take_off", "progress": (self.t_s % 1.0)},
            "path": {"strokes_px": self.strokes_px, "processed_m": self.path_m},
            "drones": {"positions_m": self.positions_m, "airborne": self.airborne},
            "targets_m": self.goals_m,
            "status": {
                "airborne": int(self.airborne.sum()),
                "n_drones": len(self.airborne),
                "min_separation_m": float(separation.min()),
                "safety_distance_m": 0.3,
                "warnings": warnings,
            },
            "gesture_map": GESTURE_MAP,
            "zone": {"size_m": ZONE_M},
            "events": self.events[-8:],
        }


@pytest.fixture
def swarm() -> Iterator[ScriptedSwarm]:
    with OperatorServer(port=0) as server, ScriptedSwarm(server) as scripted:
        yield scripted


def _airborne_heights(page: Any) -> list[float]:
    return [p[2] for p in page.evaluate("window.swarmpaint.dronePositions()")]


def test_page_loads_connects_and_renders(
    page: Any, swarm: ScriptedSwarm, artifacts_dir: Path
) -> None:
    page.goto(swarm.server.url)
    page.wait_for_function("window.swarmpaint && window.swarmpaint.connected")
    page.wait_for_function("window.swarmpaint.snapshots > 5 && window.swarmpaint.frames > 5")
    assert page.locator("#gesture-name").inner_text() == "FIVE"
    assert page.locator("#airborne").inner_text() == "0 / 3"
    assert page.locator("#gesture-map tr.current").all_inner_texts() == [
        "THUMBS UP\ttake off\thold 1.0 s"
    ]
    others = page.locator("#other-modes").inner_text()
    assert "FORMATION MODE" not in others
    assert "formation mode" in others
    assert "DRAW" in others
    assert page.locator("#warnings li").all_inner_texts() == ["hand lost"]
    assert "Space" in page.locator("#btn-emergency").inner_text()
    page.screenshot(path=str(artifacts_dir / "ui_landed.png"))


def test_drones_take_off_and_fly_a_mouse_drawn_path(
    page: Any, swarm: ScriptedSwarm, artifacts_dir: Path
) -> None:
    page.goto(swarm.server.url)
    page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots > 2")
    page.keyboard.press("t")
    page.wait_for_function(
        "window.swarmpaint.dronePositions().length === 3 && "
        "window.swarmpaint.dronePositions().every(p => p[2] > 0.9)"
    )
    assert all(h > 0.9 for h in _airborne_heights(page))
    box = page.locator("#camera").bounding_box()
    corners = [(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), (0.25, 0.75), (0.25, 0.25)]
    page.mouse.move(
        box["x"] + corners[0][0] * box["width"], box["y"] + corners[0][1] * box["height"]
    )
    page.mouse.down()
    for fx, fy in corners[1:]:
        page.mouse.move(box["x"] + fx * box["width"], box["y"] + fy * box["height"], steps=8)
    page.mouse.up()
    page.wait_for_function("window.swarmpaint.results.some(r => r.ok && r.action === 'mouse_path')")
    # the server answers as it queues the path; the swarm has taken it once it follows a path
    page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'following_path'")
    path = next(a for a in swarm.received if a["type"] == "mouse_path")
    points = np.asarray(path["points_px"])
    np.testing.assert_allclose(points[0, :2], [160.0, 120.0], atol=3.0)
    np.testing.assert_allclose(points[:, 0].max(), 480.0, atol=3.0)
    np.testing.assert_allclose(points[:, 1].max(), 360.0, atol=3.0)
    assert np.all(np.diff(points[:, 2]) >= 0)
    page.wait_for_function(
        "(() => { const p = window.swarmpaint.dronePositions();"
        " return p.length === 3 && Math.hypot(p[1][0] + 0.5, p[1][2] - 1.5) < 0.03; })()"
    )
    page.screenshot(path=str(artifacts_dir / "ui_following_path.png"))


def test_emergency_button_lands_every_drone(
    page: Any, swarm: ScriptedSwarm, artifacts_dir: Path
) -> None:
    page.goto(swarm.server.url)
    page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots > 2")
    page.locator("#btn-takeoff").click()
    page.wait_for_function("window.swarmpaint.lastSnapshot.status.airborne === 3")
    page.wait_for_function("window.swarmpaint.dronePositions().every(p => p[2] > 0.5)")
    page.locator("#btn-emergency").click()
    page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'emergency'")
    assert page.locator("#scene-alert").is_visible()
    page.screenshot(path=str(artifacts_dir / "ui_emergency.png"))
    page.wait_for_function("window.swarmpaint.lastSnapshot.status.airborne === 0")
    page.wait_for_function("window.swarmpaint.dronePositions().every(p => p[2] < 0.02)")
    assert [a["type"] for a in swarm.received] == ["take_off", "emergency_land"]
    assert page.locator("#airborne").inner_text() == "0 / 3"


def test_page_reconnects_after_the_server_restarts(page: Any) -> None:
    server = OperatorServer(port=0)
    server.start()
    port = server.port
    server.publish({"t_s": 1.0, "mode": "landed", "phase": "landed"})
    page.goto(server.url)
    page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots >= 1")
    server.stop()
    page.wait_for_function("!window.swarmpaint.connected")
    assert page.locator("#banner").is_visible()
    with OperatorServer(port=port) as again:
        again.publish({"t_s": 2.0, "mode": "hover", "phase": "hovering"})
        page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.connections === 2")
        page.wait_for_function("window.swarmpaint.lastSnapshot.t_s === 2")
        assert page.locator("#mode").inner_text() == "HOVER"


def test_token_is_required_off_loopback(page: Any) -> None:
    token = "s3cret-but-long-enough"
    with OperatorServer(host="0.0.0.0", port=0, token=token) as server:
        port = server.port
        response = page.goto(f"http://127.0.0.1:{port}/")
        assert response is not None
        assert response.status == 401
        response = page.goto(f"http://127.0.0.1:{port}/?token=wrong")
        assert response is not None
        assert response.status == 401
        server.publish({"t_s": 3.0, "mode": "landed", "phase": "landed"})
        response = page.goto(f"http://127.0.0.1:{port}/?token={token}")
        assert response is not None
        assert response.status == 200
        assert page.url == f"http://127.0.0.1:{port}/"
        page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots >= 1")


def test_token_link_opened_from_another_site_lands_on_the_screen(page: Any) -> None:
    """A token URL followed from a chat or mail page (a cross-site navigation) still works."""
    token = "s3cret-but-long-enough"
    with OperatorServer(host="0.0.0.0", port=0, token=token) as server:
        target = f"http://127.0.0.1:{server.port}/?token={token}"
        page.route(
            "http://chat.example/",
            lambda route: route.fulfill(
                content_type="text/html", body=f'<a id="link" href="{target}">screen</a>'
            ),
        )
        page.goto("http://chat.example/")
        server.publish({"t_s": 5.0, "mode": "landed", "phase": "landed"})
        with page.expect_navigation():
            page.locator("#link").click()
        assert page.url == f"http://127.0.0.1:{server.port}/"
        page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots >= 1")
