"""Where the benchmarks find the real hand data (photos, landmark files, video; paper III.B)."""

from __future__ import annotations

import os
from pathlib import Path


def default_fixtures_dir() -> Path:
    """``SWARMPAINT_FIXTURES`` or ``shared/fixtures`` beside the checkout."""
    env = os.environ.get("SWARMPAINT_FIXTURES")
    return Path(env) if env else Path(__file__).resolve().parents[3].parent / "shared" / "fixtures"
