"""Shared test fixtures: where the real hand data lives, and a folder for artifacts to look at."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from swarmpaint.errors import ModelError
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
