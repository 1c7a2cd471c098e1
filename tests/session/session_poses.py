"""Hand poses for the session tests, importable by name from any test directory's files.

(A helper in ``conftest.py`` is imported as module ``conftest``, which another directory's
``conftest.py`` replaces when several test folders run in one pytest call.)
"""

from __future__ import annotations

import numpy as np

from swarmpaint.gestures.pose import HandPose


def hand(
    x_px: float = 320.0,
    y_px: float = 240.0,
    palm_px: float = 100.0,
    roll_rad: float = 0.0,
    ratio: float = 1.0,
    tip: tuple[float, float] | None = None,
) -> HandPose:
    """A hand pose with its palm at ``(x_px, y_px)`` and the index tip at ``tip``."""
    tip_px = np.array(tip if tip is not None else (x_px, y_px - palm_px), dtype=float)
    return HandPose(np.array([x_px, y_px]), palm_px, roll_rad, ratio * palm_px, tip_px)
