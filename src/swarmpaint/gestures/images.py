"""Gestures in a still image: hands found by MediaPipe, their landmarks and gestures (paper III.B).

Used by ``swarmpaint gestures classify`` and by ``swarmpaint bench gestures`` on the real photos.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swarmpaint.config import GestureConfig
from swarmpaint.gestures.classifier import GestureClassifier
from swarmpaint.gestures.types import GESTURES


def classify_image(
    image_path: str | Path,
    model: GestureClassifier,
    hand_model: str | Path | None = None,
    cfg: GestureConfig | None = None,
) -> dict[str, Any]:
    """Hands in one image with their landmarks (pixels), handedness, gesture and confidence.

    Returns ``{"image", "width_px", "height_px", "hands": [{"handedness", "gesture",
    "confidence", "probabilities", "landmarks_px"}]}``; the gesture is ``none`` below
    ``cfg.min_confidence``. Raises the tracker's errors when its hand model is missing.
    """
    from swarmpaint.perception.landmarker import HandTracker
    from swarmpaint.perception.sources import ImageSource

    cfg = cfg or GestureConfig()
    with (
        ImageSource(image_path) as source,
        HandTracker(hand_model, running_mode="image") as tracker,
    ):
        t_s, image = next(iter(source))
        frame = tracker.detect(image, t_s)
    hands = []
    for obs in frame.hands:
        est = model.classify(obs, cfg.min_confidence)
        probs = {
            g.value: round(float(p), 4) for g, p in zip(GESTURES, est.probabilities, strict=True)
        }
        hands.append(
            {
                "handedness": obs.handedness.value,
                "gesture": est.gesture.value,
                "confidence": est.confidence,
                "probabilities": probs,
                "landmarks_px": np.round(obs.landmarks_px[:, :2], 1).tolist(),
            }
        )
    height, width = image.shape[:2]
    return {"image": str(image_path), "width_px": width, "height_px": height, "hands": hands}
