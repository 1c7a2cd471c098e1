"""Shared perception fixtures: the MediaPipe hand model (built into the cache if missing) and trackers."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from swarmpaint.errors import ModelError
from swarmpaint.perception.hand_model import ensure_model
from swarmpaint.perception.landmarker import HandTracker


@pytest.fixture(scope="session")
def hand_model_path() -> Path:
    """The built hand model; built into the user cache when missing (needs the package index)."""
    try:
        return ensure_model()
    except ModelError as exc:
        if os.environ.get("SWARMPAINT_REQUIRE_FIXTURES") == "1":
            pytest.fail(f"hand model required but unavailable: {exc}")
        pytest.skip(f"hand model unavailable: {exc}")


@pytest.fixture(scope="session")
def image_tracker(hand_model_path: Path) -> Iterator[HandTracker]:
    """IMAGE-mode tracker on unmirrored images."""
    with HandTracker(hand_model_path, running_mode="image", max_hands=2) as tracker:
        yield tracker


@pytest.fixture(scope="session")
def mirrored_tracker(hand_model_path: Path) -> Iterator[HandTracker]:
    """IMAGE-mode tracker that flips every image left-right first (selfie view)."""
    with HandTracker(hand_model_path, running_mode="image", max_hands=2, mirror=True) as tracker:
        yield tracker
