"""Debian's Chromium driven by Playwright, for the browser tests of the operator screen.

Without Chromium, Playwright or the vendored three.js the browser tests skip and say why; in CI
(``SWARMPAINT_REQUIRE_BROWSER=1``, set by ``.ci/run``) they fail instead, so a missing set-up step
cannot hide behind a skip.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from typing import Any

import pytest

from swarmpaint.errors import SwarmPaintError
from swarmpaint.ui.server import check_assets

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
