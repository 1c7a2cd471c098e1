"""Shared test fixtures: where the real hand data lives, a folder for artifacts to look at, and
Debian's Chromium driven by Playwright for the browser tests of the operator screen.

Without Chromium, Playwright or the vendored three.js the browser tests skip and say why; in CI
(``SWARMPAINT_REQUIRE_BROWSER=1``, set by ``.ci/run``) they fail instead, so a missing set-up step
cannot hide behind a skip. One Chromium serves the whole test session (Playwright's sync API
allows one at a time).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

from swarmpaint.errors import ModelError, SwarmPaintError
from swarmpaint.perception.hand_model import ensure_model

ROOT = Path(__file__).resolve().parents[1]

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI") == "true":
    # CI explores the same examples on every run, so its verdict depends on the code alone;
    # local runs keep exploring new ones.
    settings.load_profile("ci")


def _fixtures_dir() -> Path:
    env = os.environ.get("SWARMPAINT_FIXTURES")
    return Path(env) if env else ROOT.parent / "shared" / "fixtures"


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    """The real hand photos, video and golden landmarks (third-party, Apache-2.0).

    Skips when absent (a user's own clone); fails in CI, where SWARMPAINT_REQUIRE_FIXTURES=1.
    """
    path = _fixtures_dir()
    if not (path / "README.md").is_file():
        if os.environ.get("SWARMPAINT_REQUIRE_FIXTURES") == "1":
            pytest.fail(f"real hand fixtures required but missing at {path}")
        pytest.skip(f"real hand fixtures not found at {path}; set SWARMPAINT_FIXTURES")
    return path


@pytest.fixture(scope="session")
def real_hands_dir() -> Path:
    """The real-hands corpus (29 sources of real MediaPipe landmarks, permissive licences).

    Skips when absent; fails in CI, where SWARMPAINT_REQUIRE_FIXTURES=1.
    """
    env = os.environ.get("SWARMPAINT_REAL_HANDS")
    path = Path(env) if env else ROOT.parent / "shared" / "data" / "real-hands"
    if not (path / "MANIFEST.tsv").is_file():
        if os.environ.get("SWARMPAINT_REQUIRE_FIXTURES") == "1":
            pytest.fail(f"real hand corpus required but missing at {path}")
        pytest.skip(f"real hand corpus not found at {path}; set SWARMPAINT_REAL_HANDS")
    return path


@pytest.fixture(scope="session")
def artifacts_dir() -> Path:
    """``artifacts/`` in the checkout: screenshots and plots the tests write for people to look at."""
    path = ROOT / "artifacts"
    path.mkdir(exist_ok=True)
    return path


@pytest.fixture(scope="session")
def hand_model_path() -> Path:
    """The built hand model; built into the user cache when missing (needs the package index).

    Skips when it cannot be had; fails in CI, where SWARMPAINT_REQUIRE_FIXTURES=1.
    """
    try:
        return ensure_model()
    except ModelError as exc:
        if os.environ.get("SWARMPAINT_REQUIRE_FIXTURES") == "1":
            pytest.fail(f"hand model required but unavailable: {exc}")
        pytest.skip(f"hand model unavailable: {exc}")


CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WAIT_MS = 40000
"""Longest wait for a page condition; only reached when a test fails."""


def _unavailable(reason: str) -> None:
    if os.environ.get("SWARMPAINT_REQUIRE_BROWSER") == "1":
        pytest.fail(f"browser tests required but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """One headless Chromium for the whole test session."""
    from swarmpaint.ui.server import check_assets

    if shutil.which(CHROMIUM) is None:
        _unavailable(f"Debian's Chromium not found at {CHROMIUM} (apt-get install chromium)")
    try:
        check_assets()
    except SwarmPaintError as exc:
        _unavailable(str(exc))
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    """A fresh 1440 x 1000 page; fails the test on any JavaScript error."""
    context = browser.new_context(viewport={"width": 1440, "height": 1000})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.set_default_timeout(WAIT_MS)
    yield page
    context.close()
    assert errors == [], f"JavaScript errors on the page: {errors}"


class PageScreen:
    """The operator screen's side as a list: every snapshot it was sent, encoded as the page
    gets it; it sends no action."""

    def __init__(self) -> None:
        self.snapshots: list[dict[str, Any]] = []

    def publish(self, snapshot: dict[str, Any]) -> None:
        from swarmpaint.ui.protocol import encode_snapshot

        self.snapshots.append(json.loads(encode_snapshot(snapshot)))

    def actions(self) -> list[dict[str, Any]]:
        return []


@pytest.fixture
def page_screen() -> PageScreen:
    """A fresh :class:`PageScreen` for fleet playback tests."""
    return PageScreen()


def _png_claiming(width_px: int, height_px: int) -> bytes:
    """A PNG file whose header claims ``width_px`` x ``height_px`` grey pixels and which holds
    none: what a decompression bomb's header tells before its pixels are decoded."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    header = struct.pack(">IIBBBBB", width_px, height_px, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IEND", b"")


@pytest.fixture
def png_claiming() -> Any:
    """:func:`_png_claiming`, for tests of huge images that must not be decoded."""
    return _png_claiming
