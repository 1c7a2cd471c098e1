"""The operator screen on the real pipeline: runtime, operator session, fleet, simulator.

:class:`~swarmpaint.app.runtime.Runtime` runs in a background thread on a sped-up wall clock (so
the page sees motion without the test waiting in real time) and publishes to a real
:class:`OperatorServer`; Chromium clicks the buttons and draws with the mouse. Every wait is on a
condition of the page or of the published snapshots.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.config import Config
from swarmpaint.ui.server import OperatorServer

pytestmark = pytest.mark.browser

runtime = pytest.importorskip("swarmpaint.app.runtime")
fleet_module = pytest.importorskip("swarmpaint.swarm.fleet")
simulator = pytest.importorskip("swarmpaint.vehicles.simulator")
clock_module = pytest.importorskip("swarmpaint.vehicles.clock")
classifier = pytest.importorskip("swarmpaint.gestures.classifier")

SPEED = 6.0


class RecordingPublisher:
    """Passes snapshots to the server and keeps (phase, drone positions, path) for assertions."""

    def __init__(self, server: OperatorServer) -> None:
        self.server = server
        self.lock = threading.Lock()
        self.history: list[tuple[str, np.ndarray, np.ndarray]] = []

    def publish(self, snapshot: dict[str, Any]) -> None:
        self.server.publish(snapshot)
        positions = np.asarray(snapshot["drones"]["positions_m"], dtype=float)
        path = np.asarray(snapshot["path"]["processed_m"], dtype=float).reshape(-1, 3)
        with self.lock:
            self.history.append((str(snapshot["phase"]), positions, path))

    def actions(self) -> list[dict[str, Any]]:
        return self.server.actions()

    def during(self, phase: str) -> list[tuple[np.ndarray, np.ndarray]]:
        with self.lock:
            return [(pos, path) for ph, pos, path in self.history if ph == phase]


def _fast_clock() -> Any:
    """Wall-clock pacing, ``SPEED`` times faster than real time."""
    return clock_module.WallClock(
        monotonic=lambda: SPEED * time.monotonic(), sleep=lambda s: time.sleep(s / SPEED)
    )


@contextmanager
def live_pipeline(
    n_drones: int = 3, base: Config | None = None
) -> Iterator[tuple[OperatorServer, RecordingPublisher]]:
    """Server + runtime (no camera frames: mouse drawing and buttons only) in a thread, on the
    configuration ``base`` (default: the defaults)."""
    # Mouse and buttons only, no camera: the failsafe (land when no hand or camera is seen for
    # session.hand_lost_land_s) must not land the swarm while the test takes its time.
    cfg = (base or Config()).replace("session", hand_lost_land_s=3600.0)
    backend = simulator.QuadrotorSimulator(n_drones, cfg.vehicle, cfg.zone)
    stop = threading.Event()
    failures: list[BaseException] = []
    with OperatorServer(port=0) as server, fleet_module.Fleet(backend, cfg) as fleet:
        publisher = RecordingPublisher(server)
        loop = runtime.Runtime(
            cfg,
            fleet,
            runtime.ScheduledFrames([]),
            _fast_clock(),
            model=classifier.GestureClassifier(),
            publisher=publisher,
            publish_hz=20.0,
        )

        def run() -> None:
            try:
                loop.run(until=lambda _: stop.is_set())
            except BaseException as exc:
                failures.append(exc)
                raise

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        try:
            yield server, publisher
        finally:
            stop.set()
            thread.join(10)
    assert failures == [], f"runtime failed: {failures}"


def _take_off(page: Any) -> None:
    page.wait_for_function("window.swarmpaint.connected && window.swarmpaint.snapshots > 2")
    page.locator("#btn-takeoff").click()
    page.wait_for_function(
        "window.swarmpaint.lastSnapshot.phase === 'hovering' && "
        "window.swarmpaint.dronePositions().every(p => p[2] > 0.8)"
    )


def _draw_square(page: Any, lo: float = 0.35, hi: float = 0.65) -> None:
    box = page.locator("#camera").bounding_box()
    corners = [(lo, lo), (hi, lo), (hi, hi), (lo, hi), (lo, lo)]

    def at(fx: float, fy: float) -> tuple[float, float]:
        return box["x"] + fx * box["width"], box["y"] + fy * box["height"]

    page.mouse.move(*at(*corners[0]))
    page.mouse.down()
    for corner in corners[1:]:
        page.mouse.move(*at(*corner), steps=10)
    page.mouse.up()


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.einsum("pkd,kd->pk", points[:, None] - a[None], ab) / np.maximum(
        np.einsum("kd,kd->k", ab, ab), 1e-12
    )
    closest = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - closest, axis=2).min(axis=1)  # type: ignore[no-any-return]


def test_a_mouse_drawn_square_is_flown(page: Any, artifacts_dir: Path) -> None:
    with live_pipeline() as (server, publisher):
        page.goto(server.url)
        _take_off(page)
        _draw_square(page)
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'following_path'")
        # No hand (here no camera either) while the mouse path is flown: the status says what
        # the swarm really does.
        warnings = page.locator("#warnings li").all_inner_texts()
        assert any(" lost: swarm flying the path" in w for w in warnings), warnings
        assert not any("holding position" in w for w in warnings), warnings
        page.wait_for_function("window.swarmpaint.lastSnapshot.path.processed_m.length > 10")
        page.wait_for_function(
            "(() => { const p = window.swarmpaint.dronePositions();"
            " const zs = p.map(q => q[2]); return Math.max(...zs) > 1.02; })()"
        )
        page.screenshot(path=str(artifacts_dir / "ui_e2e_following_path.png"))
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'hovering'")
    flown = publisher.during("following_path")
    path_m = flown[-1][1]
    centroids = np.array([pos.mean(axis=0) for pos, _ in flown])
    # The square spans 30 % of the screen: 0.6 m wide, 0.6 m high, at zero depth.
    np.testing.assert_allclose(np.ptp(path_m[:, 0]), 0.6, atol=0.08)
    np.testing.assert_allclose(np.ptp(path_m[:, 2]), 0.6, atol=0.08)
    np.testing.assert_allclose(path_m[:, 1], 0.0, atol=1e-9)
    assert np.mean(_distance_to_polyline(centroids, path_m)) < 0.1
    lo, hi = path_m.min(axis=0), path_m.max(axis=0)
    corners_xz = np.array([[lo[0], lo[2]], [hi[0], lo[2]], [hi[0], hi[2]], [lo[0], hi[2]]])
    reach_m = np.linalg.norm(centroids[None, :, [0, 2]] - corners_xz[:, None], axis=2).min(axis=1)
    assert np.all(reach_m < 0.15), f"closest approach to each corner [m]: {reach_m}"


def test_emergency_button_lands_every_drone_of_the_real_fleet(
    page: Any, artifacts_dir: Path
) -> None:
    with live_pipeline() as (server, publisher):
        page.goto(server.url)
        _take_off(page)
        page.locator("#btn-emergency").click()
        page.wait_for_function("window.swarmpaint.lastSnapshot.mode === 'emergency'")
        page.wait_for_function(
            "window.swarmpaint.lastSnapshot.status.airborne === 0 && "
            "window.swarmpaint.dronePositions().every(p => p[2] < 0.05)"
        )
        page.screenshot(path=str(artifacts_dir / "ui_e2e_emergency_landed.png"))
        final = json.loads(server.latest() or "{}")
    assert final["drones"]["airborne"] == [False, False, False]
    assert max(p[2] for p in final["drones"]["positions_m"]) < 0.05
    assert any(ph == "emergency" for ph, _, _ in publisher.history)


def test_the_demo_is_shown_from_take_off_to_landing(page: Any, artifacts_dir: Path) -> None:
    operator_runs = pytest.importorskip("swarmpaint.app.operator_runs")
    demo = pytest.importorskip("swarmpaint.experiments.make_demo_recording")
    recording = pytest.importorskip("swarmpaint.perception.recording")
    _, frames = recording.read_recording(demo.bundled_demo_path())
    results: list[Any] = []
    with OperatorServer(port=0) as server:
        publisher = RecordingPublisher(server)
        page.goto(server.url)
        page.wait_for_function("window.swarmpaint.connected")

        def run() -> None:
            results.append(
                operator_runs.run_recording(Config(), frames, _fast_clock(), publisher=publisher)
            )

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        page.wait_for_function(
            "window.swarmpaint.lastSnapshot && window.swarmpaint.lastSnapshot.camera.hands.length"
            " && window.swarmpaint.dronePositions().length === 3"
        )
        page.wait_for_function("window.swarmpaint.dronePositions().every(p => p[2] > 0.8)")
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'following_path'")
        page.screenshot(path=str(artifacts_dir / "ui_demo_following_path.png"))
        page.wait_for_function(
            "(() => { const s = window.swarmpaint.lastSnapshot;"
            " return s.mode === 'formation' && s.phase === 'formation' && s.camera.hands.length"
            " && s.gesture.stable === 'five'; })()"
        )
        assert page.locator("#gesture-map tr.active").count() >= 1
        page.screenshot(path=str(artifacts_dir / "ui_demo_formation.png"))
        page.wait_for_function(
            "window.swarmpaint.lastSnapshot.mode === 'landed' && "
            "window.swarmpaint.lastSnapshot.status.airborne === 0 && "
            "window.swarmpaint.dronePositions().every(p => p[2] < 0.05)"
        )
        thread.join(60)
    assert [c.name for c in results[0].commands] == list(demo.DEMO_COMMANDS)
    phases = [ph for ph, _, _ in publisher.history]
    assert {"taking_off", "hovering", "following_path", "formation", "landing"} <= set(phases)
