"""Shared perception fixtures: trackers over the hand model (``hand_model_path``, tests/conftest.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from swarmpaint.perception.landmarker import HandTracker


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
