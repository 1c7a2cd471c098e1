"""Layout of the operator screen in Chromium: the emergency-land button is always in view.

At every window size from 1024 x 600 up, and on a portrait tablet and a phone, with the longest
warnings the session shows, the EMERGENCY LAND button lies wholly inside the viewport without
scrolling, nothing covers its centre, and the page still shows the camera and the flight zone,
whose 3D view frames the whole zone box.
A screenshot at 1366 x 768 goes to ``artifacts/`` for people to look at.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_ui_browser import GESTURE_MAP, _hand_px

from swarmpaint.ui.server import OperatorServer

pytestmark = pytest.mark.browser

VIEWPORTS = [
    (1024, 600, False),
    (1024, 768, False),
    (1366, 768, False),
    (1600, 1000, False),
    (1920, 1080, False),
    (768, 1024, True),
    (390, 844, True),
]
WARNINGS = [
    "camera: cannot open camera 0 (is another program using it?) (draw with the mouse on the "
    "camera view)",
    "hand lost: landing in 12 s unless a hand is seen",
    "geofence: 2 drone(s) outside",
    "separation 0.21 m below 0.30 m",
    "refused: fly_path: line of 5 drones spans 2.40 m > geofence 1.80 m",
]


def busy_snapshot() -> dict[str, Any]:
    """A snapshot with every panel full: warnings, a pending hold, a path, many events."""
    return {
        "t_s": 12.3,
        "mode": "draw",
        "phase": "following_path",
        "camera": {
            "width_px": 640,
            "height_px": 480,
            "image_jpeg_b64": None,
            "hands": [
                {
                    "landmarks_px": _hand_px(np.array([320.0, 260.0]), 60.0, 0.0),
                    "handedness": "right",
                }
            ],
        },
        "gesture": {"name": "one", "confidence": 0.93, "stable": "one", "held_s": 1.2},
        "pending": {"command": "fly_path", "progress": 0.4},
        "path": {
            "strokes_px": [[[100.0, 100.0], [300.0, 120.0], [400.0, 300.0]]],
            "processed_m": [[-0.6, 0.0, 1.5], [0.0, 0.0, 1.4], [0.3, 0.0, 0.8]],
        },
        "drones": {
            "positions_m": [[-0.5, 0.0, 1.0], [0.0, 0.0, 1.0], [0.5, 0.0, 1.0]],
            "airborne": [True, True, True],
        },
        "targets_m": [[-0.5, 0.0, 1.0], [0.0, 0.0, 1.0], [0.5, 0.0, 1.0]],
        "status": {
            "airborne": 3,
            "n_drones": 3,
            "min_separation_m": 0.21,
            "safety_distance_m": 0.3,
            "warnings": WARNINGS,
        },
        "gesture_map": GESTURE_MAP,
        "zone": {"size_m": [2.0, 2.0, 2.0]},
        "events": [f"t={k}.0 s event number {k}" for k in range(8)],
    }


@pytest.fixture(scope="module")
def busy_server() -> Iterator[OperatorServer]:
    with OperatorServer(port=0) as server:
        server.publish(busy_snapshot())
        yield server


@contextmanager
def _opened(browser: Any, url: str, width: int, height: int, mobile: bool = False) -> Iterator[Any]:
    """The operator screen in a fresh browser window of that size, first frames drawn.

    The page must raise no script error from loading to the end of the block.
    """
    context = browser.new_context(
        viewport={"width": width, "height": height}, is_mobile=mobile, has_touch=mobile
    )
    errors: list[str] = []
    try:
        page = context.new_page()
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(url)
        page.wait_for_function("window.swarmpaint.frames > 5")
        yield page
        assert errors == []
    finally:
        context.close()


def _inside(box: dict[str, float], width: int, height: int) -> bool:
    right, bottom = box["x"] + box["width"], box["y"] + box["height"]
    return box["x"] >= 0 and box["y"] >= 0 and right <= width and bottom <= height


@pytest.mark.parametrize(("width", "height", "mobile"), VIEWPORTS, ids=lambda v: str(v))
def test_emergency_button_is_in_view_without_scrolling(
    browser: Any, busy_server: OperatorServer, width: int, height: int, mobile: bool
) -> None:
    with _opened(browser, busy_server.url, width, height, mobile) as page:
        page.wait_for_function(
            f"document.querySelectorAll('#warnings li').length === {len(WARNINGS)}"
        )
        assert page.evaluate("window.scrollY") == 0
        button = page.locator("#btn-emergency")
        box = button.bounding_box()
        assert box is not None
        assert _inside(box, width, height), f"{box} outside {width} x {height}"
        assert box["height"] >= 44, "too small to hit on a touch screen"
        hit = page.evaluate(
            "([x, y]) => document.elementFromPoint(x, y)?.closest('#btn-emergency') !== null",
            [box["x"] + box["width"] / 2, box["y"] + box["height"] / 2],
        )
        assert hit, "something covers the emergency button"
        for panel in ("#camera", "#scene"):
            seen = page.locator(panel).bounding_box()
            assert seen is not None
            assert seen["width"] > 0.3 * width or seen["width"] > 300


def test_screenshot_at_1366x768(
    browser: Any, busy_server: OperatorServer, artifacts_dir: Path
) -> None:
    with _opened(browser, busy_server.url, 1366, 768) as page:
        page.wait_for_function(
            f"document.querySelectorAll('#warnings li').length === {len(WARNINGS)}"
        )
        page.screenshot(path=str(artifacts_dir / "ui_layout_1366x768.png"))
        for size in ((390, 844), (768, 1024), (1024, 600)):
            page.set_viewport_size({"width": size[0], "height": size[1]})
            page.wait_for_function("window.swarmpaint.frames > 5")
            page.screenshot(path=str(artifacts_dir / f"ui_layout_{size[0]}x{size[1]}.png"))


@pytest.mark.parametrize(("width", "height", "mobile"), VIEWPORTS, ids=lambda v: str(v))
def test_flight_zone_box_fills_its_view_at_every_window_size(
    browser: Any, busy_server: OperatorServer, width: int, height: int, mobile: bool
) -> None:
    """All eight corners of the zone box are on screen, and the box spans most of the view."""
    with _opened(browser, busy_server.url, width, height, mobile) as page:
        extent = page.evaluate("window.swarmpaint.zoneExtent()")
    assert 0.8 < extent <= 0.92 + 1e-3, f"zone box reaches {extent:.3f} of the view"


def test_a_show_sized_zone_is_fitted_to_the_view_again(browser: Any) -> None:
    """A new zone of another shape (a 40 x 30 x 10 m show zone) is framed anew, not clipped."""
    snapshot = busy_snapshot()
    with OperatorServer(port=0) as server:
        server.publish(snapshot)
        with _opened(browser, server.url, 1440, 1000) as page:
            server.publish({**snapshot, "zone": {"size_m": [40.0, 30.0, 10.0]}})
            page.wait_for_function("window.swarmpaint.lastSnapshot?.zone?.size_m?.[0] === 40")
            extent = page.evaluate("window.swarmpaint.zoneExtent()")
    assert 0.8 < extent <= 0.92 + 1e-3, f"zone box reaches {extent:.3f} of the view"
