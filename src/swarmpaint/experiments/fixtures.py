"""Where the benchmarks find the real hand data (photos, landmark files, video, the real-hands
corpus; paper III.B)."""

from __future__ import annotations

import os
from pathlib import Path


def default_fixtures_dir() -> Path:
    """``SWARMPAINT_FIXTURES`` or ``shared/fixtures`` beside the checkout."""
    env = os.environ.get("SWARMPAINT_FIXTURES")
    return Path(env) if env else Path(__file__).resolve().parents[3].parent / "shared" / "fixtures"


def default_real_hands_dir() -> Path:
    """``SWARMPAINT_REAL_HANDS`` or ``shared/data/real-hands`` beside the checkout."""
    env = os.environ.get("SWARMPAINT_REAL_HANDS")
    root = Path(__file__).resolve().parents[3].parent
    return Path(env) if env else root / "shared" / "data" / "real-hands"
