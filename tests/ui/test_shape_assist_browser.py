"""Shape assist on the operator screen, in Chromium, on the real pipeline.

A wobbly square drawn with the mouse on the camera view (a slow drift off its sides, as a hand
drifts, and a little tremor) gets the fitted square suggested: drawn dashed over the stroke with its
name, as a dashed path in the 3D view, and with the answers and their keys and gestures. Accepted,
the real session flies it, and the real fleet follows the fitted square; kept, the stroke as drawn.
The same square drawn by a hand (synthetic landmarks through the shipped gesture classifier, as in
the demo) is suggested, accepted with the four gesture and flown.
The runtime, session, fleet and quadrotor simulator run as in ``test_ui_end_to_end``; every wait
is on a condition of the page or the published snapshots.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_ui_end_to_end import (
    RecordingPublisher,
    _distance_to_polyline,
    _fast_clock,
    _take_off,
    live_pipeline,
)
from test_ui_layout import VIEWPORTS, busy_snapshot

from swarmpaint.config import Config
from swarmpaint.gestures.types import Gesture
from swarmpaint.session.shape_assist import ShapeSuggestion, fit_shape
from swarmpaint.trajectory.processing import screen_to_world
from swarmpaint.ui.server import OperatorServer

pytestmark = pytest.mark.browser

CORNERS_PX = np.array([[160, 120], [480, 120], [480, 360], [160, 360], [160, 120]], float)
"""320 x 240 px on the 640 x 480 camera view: a 1 m square in the 2 m zone."""
LIME = (163, 230, 53)
"""The suggestion's colour on the canvas (``SUGGESTION_COLOUR``, #a3e635)."""


def _wobbly_square_px(n: int = 240, u: np.ndarray | None = None) -> np.ndarray:
    """``n`` points around :data:`CORNERS_PX` with a slow 10 px drift and a 1.5 px tremor
    (or the points at sides drawn ``u`` 0..4)."""
    u = np.linspace(0.0, 4.0, n) if u is None else np.asarray(u, dtype=float)
    k = np.minimum(u.astype(int), 3)
    f = u - k
    on = CORNERS_PX[k] + (CORNERS_PX[k + 1] - CORNERS_PX[k]) * f[:, None]
    drift = 10.0 * np.column_stack([np.sin(0.9 * u + 0.3), np.cos(0.7 * u)])
    tremor = 1.5 * np.column_stack([np.sin(2 * np.pi * 2.2 * u), np.cos(2 * np.pi * 1.9 * u)])
    drawn: np.ndarray = on + drift + tremor
    return drawn


def _draw(page: Any, points_px: np.ndarray) -> None:
    box = page.locator("#camera").bounding_box()

    def at(p: np.ndarray) -> tuple[float, float]:
        return box["x"] + p[0] / 640 * box["width"], box["y"] + p[1] / 480 * box["height"]

    page.mouse.move(*at(points_px[0]))
    page.mouse.down()
    for p in points_px[1:]:
        page.mouse.move(*at(p))
    page.mouse.up()


def _suggestion(page: Any) -> dict[str, Any]:
    page.wait_for_function("!!window.swarmpaint.lastSnapshot?.path?.suggestion")
    suggestion: dict[str, Any] = page.evaluate("window.swarmpaint.lastSnapshot.path.suggestion")
    return suggestion


def _lime_pixels_along(page: Any, a: list[float], b: list[float]) -> int:
    """How many of 40 canvas pixels along the segment a..b [px] are the suggestion's colour."""
    return int(
        page.evaluate(
            """([a, b, lime]) => {
              const c = document.getElementById("camera").getContext("2d");
              let hits = 0;
              for (let k = 0; k < 40; k++) {
                const x = Math.round(a[0] + (b[0] - a[0]) * (k + 0.5) / 40);
                const y = Math.round(a[1] + (b[1] - a[1]) * (k + 0.5) / 40);
                const [r, g, bl] = c.getImageData(x, y, 1, 1).data;
                if (Math.abs(r - lime[0]) + Math.abs(g - lime[1]) + Math.abs(bl - lime[2]) < 60) hits++;
              }
              return hits;
            }""",
            [a, b, list(LIME)],
        )
    )


def test_a_wobbly_square_shows_the_fitted_square_and_is_flown_once_accepted(
    page: Any, artifacts_dir: Path
) -> None:
    cfg = Config()
    with live_pipeline() as (server, publisher):
        page.goto(server.url)
        _take_off(page)
        _draw(page, _wobbly_square_px())
        s = _suggestion(page)
        assert s["kind"] == "polygon"
        assert s["source"] == "mouse"
        assert len(s["corners_px"]) == 4
        assert page.locator("#mode").inner_text() == "DRAW"
        assert page.evaluate("window.swarmpaint.lastSnapshot.phase") == "hovering"
        # the overlay: the answers with their keys and gestures, the shape drawn on the canvas
        # along each side between its corners, its path in the 3D view
        assist = page.locator("#assist")
        assert assist.is_visible()
        assert page.locator("#assist-title").inner_text().startswith(s["label"].upper())
        assert page.locator("#accept-gesture").inner_text() == "OR FOUR"
        assert page.locator("#keep-gesture").inner_text() == "OR ROCK"
        corners = s["corners_px"]
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            assert _lime_pixels_along(page, a, b) >= 15, (a, b)
        page.wait_for_function("window.swarmpaint.previewPoints() > 20")
        page.screenshot(path=str(artifacts_dir / "ui_shape_suggested.png"))
        page.locator("#camera").screenshot(
            path=str(artifacts_dir / "ui_shape_suggested_camera.png")
        )
        preview_m = np.asarray(s["preview_m"])

        page.keyboard.press("a")
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'following_path'")
        assert not assist.is_visible()
        page.wait_for_function("window.swarmpaint.lastSnapshot.path.shapes[0] === 'polygon'")
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'hovering'")
    flown = publisher.during("following_path")
    path_m = flown[-1][1]
    np.testing.assert_allclose(path_m, preview_m, atol=1e-9)
    # the flown path is the fitted square (not the wobbly stroke): on its outline in metres,
    # every corner a right angle
    square_m = screen_to_world(np.asarray(s["points_px"]), None, cfg.screen, cfg.zone)
    assert _distance_to_polyline(path_m, square_m).max() < 1e-6
    corners_m = screen_to_world(np.asarray(corners), None, cfg.screen, cfg.zone)
    sides = np.diff(np.vstack([corners_m, corners_m[:1]]), axis=0)
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", sides, np.roll(sides, -1, axis=0)), 0, atol=1e-6
    )
    # and the swarm followed it: centroid near the path, each corner reached
    centroids = np.array([pos.mean(axis=0) for pos, _ in flown])
    assert np.mean(_distance_to_polyline(centroids, path_m)) < 0.1
    reach_m = np.linalg.norm(centroids[None, :, :] - corners_m[:, None], axis=2).min(axis=1)
    assert np.all(reach_m < 0.15), f"closest approach to each corner [m]: {reach_m}"


def test_keep_as_drawn_flies_the_stroke_itself(page: Any, artifacts_dir: Path) -> None:
    with live_pipeline() as (server, publisher):
        page.goto(server.url)
        _take_off(page)
        _draw(page, _wobbly_square_px())
        s = _suggestion(page)
        page.locator("#btn-keep").click()
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'following_path'")
        assert not page.locator("#assist").is_visible()
        shapes = page.evaluate("window.swarmpaint.lastSnapshot.path.shapes")
        page.screenshot(path=str(artifacts_dir / "ui_shape_kept.png"))
    assert shapes == [None]
    path_m = publisher.during("following_path")[-1][1]
    square_m = screen_to_world(np.asarray(s["points_px"]), None, Config().screen, Config().zone)
    # the wobble is still there: the flown path leaves the fitted square by centimetres
    assert _distance_to_polyline(path_m, square_m).max() > 0.02


def test_with_a_grid_the_grid_is_drawn_and_the_square_lands_on_its_lines(
    page: Any, artifacts_dir: Path
) -> None:
    """``trajectory.snap_grid_m = 0.5``: the camera view draws the grid's six inner lines while
    drawing (none before), and the wobbly square, drifting up to 10 px off, is suggested with
    its corners on the lines: exactly :data:`CORNERS_PX`."""
    grid = Config().replace("trajectory", snap_grid_m=0.5)
    with live_pipeline(base=grid) as (server, _):
        page.goto(server.url)
        _take_off(page)
        assert page.locator("#camera").get_attribute("data-grid-lines") == "0"  # hover mode
        _draw(page, _wobbly_square_px())
        s = _suggestion(page)
        assert page.locator("#camera").get_attribute("data-grid-lines") == "6"
        assert s["label"] == "square"
        np.testing.assert_allclose(
            np.sort(s["corners_px"], axis=0)[[0, -1]], [[160, 120], [480, 360]], atol=1e-6
        )
        lit = page.evaluate(
            """() => {
              const c = document.getElementById("camera").getContext("2d");
              let lit = 0;  // pixels of the line x = -0.5 m above the square that are light
              for (let y = 0; y < 100; y++) {
                const [r, g, b] = c.getImageData(160, y, 1, 1).data;
                if (Math.min(r, g, b) > 90) lit++;
              }
              return lit;
            }"""
        )
        page.locator("#camera").screenshot(path=str(artifacts_dir / "ui_shape_grid_camera.png"))
    assert lit >= 20  # the grid's light dashes (3 px in 8) over the dark background


def _hand_script() -> list[Any]:
    """Take off, drawing mode, the wobbly square drawn by hand in 7 s, pen up, four (accept),
    okay (fly), watch it flown, land: a scripted synthetic hand, as the demo's."""
    demo = pytest.importorskip("swarmpaint.experiments.make_demo_recording")

    def tip(u: float) -> Any:
        side = min(max((u - 0.05) / 0.9, 0.0), 1.0) * 4.0
        x, y = _wobbly_square_px(u=np.array([side]))[0]
        return demo.HandAt(tip_px=(float(x), float(y)))

    end = tip(1.0)
    segment = demo.Segment
    return demo.render(
        [
            segment("no hand", 1.0, None),
            segment("take off", 1.8, Gesture.THUMBS_UP),
            segment("swarm climbs", 3.5, None),
            segment("drawing mode", 1.2, Gesture.ONE),
            segment("release", 0.8, Gesture.TWO, lambda u: tip(0.0)),
            segment("draw the square", 7.0, Gesture.ONE, tip),
            segment("pen up: the square is suggested", 8.0, Gesture.TWO, lambda u: end),
            segment("accept (four)", 1.0, Gesture.FOUR, lambda u: end),
            segment("fly (okay)", 1.2, Gesture.OKAY),
            segment("watch", 20.0, Gesture.FIVE),
            segment("land", 2.4, Gesture.THUMBS_UP),
            segment("swarm lands", 4.0, None),
        ]
    )


def test_a_square_drawn_by_hand_is_suggested_accepted_with_four_and_flown(
    page: Any, artifacts_dir: Path
) -> None:
    import threading

    operator_runs = pytest.importorskip("swarmpaint.app.operator_runs")
    frames = _hand_script()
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
        # shown while the replay runs on: the bar and the suggestion checked in one page turn
        page.wait_for_function(
            "!!window.swarmpaint.lastSnapshot?.path?.suggestion && "
            "!document.getElementById('assist').hidden"
        )
        s = page.evaluate("window.swarmpaint.suggestionsSeen.at(-1)")
        page.screenshot(path=str(artifacts_dir / "ui_shape_suggested_by_hand.png"))
        page.wait_for_function("window.swarmpaint.lastSnapshot.phase === 'following_path'")
        assert page.evaluate("window.swarmpaint.lastSnapshot.path.shapes") == ["polygon"]
        page.wait_for_function(
            "window.swarmpaint.lastSnapshot.mode === 'landed' && "
            "window.swarmpaint.lastSnapshot.status.airborne === 0"
        )
        thread.join(60)
    assert s["source"] == "hand"
    assert len(s["corners_px"]) == 4
    commands = [(c.name, c.source) for c in results[0].commands]
    assert commands[3:6] == [
        ("pen_up", "gesture"),
        ("accept_shape", "gesture"),
        ("fly_path", "gesture"),
    ]
    flown = publisher.during("following_path")
    path_m = flown[-1][1]
    cfg = Config()
    square_m = screen_to_world(np.asarray(s["points_px"]), None, cfg.screen, cfg.zone)
    assert _distance_to_polyline(path_m, square_m).max() < 1e-6
    centroids = np.array([pos.mean(axis=0) for pos, _ in flown])
    assert np.mean(_distance_to_polyline(centroids, path_m)) < 0.1


@pytest.mark.parametrize(("width", "height", "mobile"), VIEWPORTS, ids=lambda v: str(v))
def test_the_answers_fit_on_the_camera_view_at_every_window_size(
    browser: Any, width: int, height: int, mobile: bool, artifacts_dir: Path
) -> None:
    """With every panel full, the suggestion bar lies on the camera view, both answers can be
    hit, and the emergency button is still in view and uncovered."""
    shape = fit_shape(_wobbly_square_px(), Config())
    assert shape is not None
    snapshot = busy_snapshot()
    snapshot["path"] = {
        "strokes_px": [_wobbly_square_px().tolist()],
        "shapes": [None],
        "processed_m": [],
        "suggestion": ShapeSuggestion(shape, 0, 1, "hand", None).as_dict(),
    }
    snapshot["gesture_map"] = [
        *snapshot["gesture_map"],
        {"mode": "draw", "gesture": "four", "command": "accept_shape", "hold_s": 0.2},
        {"mode": "draw", "gesture": "rock", "command": "keep_stroke", "hold_s": 0.2},
    ]
    context = browser.new_context(
        viewport={"width": width, "height": height}, is_mobile=mobile, has_touch=mobile
    )
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        with OperatorServer(port=0) as server:
            server.publish(snapshot)
            page.goto(server.url)
            page.wait_for_function("window.swarmpaint.suggestionsSeen.length > 0")
            page.wait_for_function("window.swarmpaint.frames > 3")
            camera = page.locator("#camera").bounding_box()
            bar = page.locator("#assist").bounding_box()
            assert camera is not None
            assert bar is not None
            assert bar["x"] >= camera["x"] - 0.5
            assert bar["y"] >= camera["y"] - 0.5
            assert bar["x"] + bar["width"] <= camera["x"] + camera["width"] + 0.5
            assert bar["y"] + bar["height"] <= camera["y"] + camera["height"] + 0.5
            assert bar["height"] < 0.5 * camera["height"], "the bar hides the drawing"
            for button in ("#btn-accept", "#btn-keep", "#btn-emergency"):
                box = page.locator(button).bounding_box()
                assert box is not None
                assert box["y"] + box["height"] <= height
                assert box["x"] + box["width"] <= width
                hit = page.evaluate(
                    "([sel, x, y]) => document.elementFromPoint(x, y)?.closest(sel) !== null",
                    [button, box["x"] + box["width"] / 2, box["y"] + box["height"] / 2],
                )
                assert hit, f"something covers {button}"
            if (width, height) == (390, 844):
                page.locator("#camera").screenshot(
                    path=str(artifacts_dir / "ui_shape_suggested_390x844.png")
                )
            assert errors == []
    finally:
        context.close()


def _play(page: Any, server: OperatorServer, cfg: Config, frames: list[Any]) -> Any:
    """The page connected, then ``frames`` (a scripted hand) played through the real pipeline
    into ``server`` in a thread, six times faster than real time; returns the thread."""
    import threading

    operator_runs = pytest.importorskip("swarmpaint.app.operator_runs")
    page.goto(server.url)
    page.wait_for_function("window.swarmpaint.connected")
    thread = threading.Thread(
        target=operator_runs.run_recording,
        args=(cfg, frames, _fast_clock()),
        kwargs={"publisher": RecordingPublisher(server)},
        daemon=True,
    )
    thread.start()
    return thread


def _wait_for_drones_on(page: Any, slots: np.ndarray) -> None:
    """Until the 3D view shows a drone within 8 cm of every slot."""
    page.wait_for_function(
        """(slots) => {
          const pos = window.swarmpaint.dronePositions();
          return slots.every((s) => pos.some((p) => Math.hypot(p[0] - s[0], p[1] - s[1], p[2] - s[2]) < 0.08));
        }""",
        arg=slots.tolist(),
        timeout=60_000,
    )


def _formation_script(then: list[tuple[Any, ...]] | None = None) -> list[Any]:
    """Take off and formation mode by hand (rock), then ``then`` (segments as
    ``(name, seconds, gesture[, pose])``; default: a relaxed hand while the mouse draws)."""
    demo = pytest.importorskip("swarmpaint.experiments.make_demo_recording")
    rest = then or [("the mouse draws a figure", 150.0, Gesture.NONE)]
    return demo.render(
        [
            demo.Segment("no hand", 1.0, None),
            demo.Segment("take off", 1.8, Gesture.THUMBS_UP),
            demo.Segment("swarm climbs", 3.5, None),
            demo.Segment("formation mode", 1.2, Gesture.ROCK),
            *(demo.Segment(*segment) for segment in rest),
        ]
    )


def test_a_figure_drawn_in_formation_mode_shows_how_many_fit_and_is_flown(
    page: Any, artifacts_dir: Path
) -> None:
    """Formation mode: a circle drawn with the mouse is offered with a ring per drone and the
    count that fits, in the answers' bar; Fly figure (A) sends the swarm onto it (issue 12)."""
    cfg = Config().replace("swarm", n_drones=6)
    frames = _formation_script()
    with OperatorServer(port=0) as server:
        thread = _play(page, server, cfg, frames)
        page.wait_for_function("window.swarmpaint.lastSnapshot?.mode === 'formation'")
        a = np.linspace(0.0, 2.0 * np.pi, 90)
        _draw(page, np.column_stack([320 + 150 * np.cos(a), 200 + 150 * np.sin(a)]))
        s = _suggestion(page)
        assert s["kind"] == "figure"
        assert (s["n_drones"], s["fits"]) == (6, 9)
        assert page.locator("#assist-title").inner_text() == "FIGURE OF 6 DRONES (9 FIT)?"
        assert page.locator("#btn-accept").inner_text().startswith("Fly figure")
        assert page.locator("#btn-keep").inner_text().startswith("Discard")
        slots = np.asarray(s["slots_m"])
        # a ring on the canvas round each slot's place (the camera view shows x and z)
        for x, _, z in slots:
            px = [(x / 2.0 + 0.5) * 640, (1 - z / 2.0) * 480]
            assert _lime_pixels_along(page, [px[0] - 7, px[1]], [px[0] + 7, px[1]]) >= 2
        page.screenshot(path=str(artifacts_dir / "ui_figure_offered.png"))
        assert page.evaluate("window.swarmpaint.lastSnapshot.phase") != "formation"
        page.keyboard.press("a")
        _wait_for_drones_on(page, slots)
        assert page.locator("#assist").is_hidden()
        page.screenshot(path=str(artifacts_dir / "ui_figure_flown.png"))
        thread.join(120)


def _hand_figure_script() -> list[Any]:
    """Formation mode by hand, then the figure pen (one) round a circle, held at its end while
    the page looks, a relaxed hand while the offer shows, and rock to fly it."""
    demo = pytest.importorskip("swarmpaint.experiments.make_demo_recording")

    def circle(u: float) -> Any:
        a = 2.0 * np.pi * float(np.clip((u - 0.1) / 0.8, 0.0, 1.0))
        return demo.HandAt(tip_px=(320.0 + 130.0 * np.cos(a), 190.0 + 130.0 * np.sin(a)))

    return _formation_script(
        [
            ("relax", 0.6, Gesture.NONE),
            ("draw a circle (one)", 6.0, Gesture.ONE, circle),
            ("the pen rests at its end (one)", 40.0, Gesture.ONE, lambda u: circle(1.0)),
            ("relax: the figure is offered", 30.0, Gesture.NONE),
            ("fly it (rock)", 1.2, Gesture.ROCK),
            ("watch", 90.0, Gesture.NONE),
        ]
    )


def test_a_figure_drawn_by_hand_grows_on_the_camera_view_and_rock_flies_it(
    page: Any, artifacts_dir: Path
) -> None:
    """Formation mode by hand (issue 12): the scripted hand, read by the real classifier, holds
    the figure pen round a circle; the camera view draws the figure as it grows, the bar offers
    it with rock as the gesture that flies it, and rock sends the swarm onto it."""
    cfg = Config().replace("swarm", n_drones=6)
    with OperatorServer(port=0) as server:
        thread = _play(page, server, cfg, _hand_figure_script())
        # The whole circle drawn, the pen still down: the camera view shows it in lime.
        page.wait_for_function(
            """() => {
              const f = window.swarmpaint.lastSnapshot?.path?.figure_px || [];
              return f.length > 60 && Math.hypot(f.at(-1)[0] - 450, f.at(-1)[1] - 190) < 3;
            }""",
            timeout=60_000,
        )
        drawn = np.asarray(page.evaluate("window.swarmpaint.lastSnapshot.path.figure_px"))
        assert np.ptp(drawn, axis=0).min() > 200  # round the whole circle, 260 px across
        # two animation frames later the canvas shows it
        page.evaluate("new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))")
        page.screenshot(path=str(artifacts_dir / "ui_figure_by_hand.png"))
        hint = page.locator("#camera-hint").inner_text()
        assert hint == "draw a figure for the swarm: mouse, or hold one"
        # across the circle's left side (the hand covers its right, where the tip rests)
        assert _lime_pixels_along(page, [184.0, 190.0], [196.0, 190.0]) >= 2
        s = _suggestion(page)
        assert (s["kind"], s["source"], s["n_drones"]) == ("figure", "hand", 6)
        assert s["fits"] >= 6
        assert page.locator("#accept-gesture").inner_text() == "OR ROCK"
        assert page.evaluate("window.swarmpaint.lastSnapshot.path.figure_px.length") == 0
        slots = np.asarray(s["slots_m"])
        _wait_for_drones_on(page, slots)
        assert page.locator("#assist").is_hidden()
        thread.join(120)
