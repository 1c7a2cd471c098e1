"""Hand pose for continuous control: palm centre, palm size, roll and thumb-index opening.

Paper III.A: in formation mode "the distance between the hand's fingers defines the relative
distance between swarm units, the inclination of the hand controls the rotation of the swarm,
while the hand position on the screen defines the position of formation's center"; Eq. 1 takes
the palm size ``h_s`` for depth. Definitions (MediaPipe landmark indices):

- palm centre: mean of the wrist (0) and the four finger MCP joints (5, 9, 13, 17), pixels;
- palm size: image distance from the wrist (0) to the middle-finger MCP (9), pixels;
- roll: angle of the wrist -> middle-MCP direction from image "up", positive when the fingers
  lean to the right of the image (clockwise on screen), radians in (-pi, pi];
- thumb-index: image distance between the thumb tip (4) and the index tip (8), in pixels and as a
  ratio of the palm size (so it does not change with the distance to the camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.perception.types import HandObservation

WRIST, THUMB_TIP, INDEX_MCP, INDEX_TIP, MIDDLE_MCP, RING_MCP, LITTLE_MCP = 0, 4, 5, 8, 9, 13, 17
_PALM = (WRIST, INDEX_MCP, MIDDLE_MCP, RING_MCP, LITTLE_MCP)


@dataclass(frozen=True)
class HandPose:
    """Continuous hand pose in screen pixels (x right, y down)."""

    palm_center_px: npt.NDArray[np.float64]
    """Palm centre ``(2,)`` [px]."""
    palm_size_px: float
    """Wrist to middle-finger MCP [px]."""
    roll_rad: float
    """In-plane hand inclination from image up, positive clockwise on screen [rad]."""
    thumb_index_px: float
    """Thumb tip to index tip [px]."""
    index_tip_px: npt.NDArray[np.float64]
    """Index fingertip ``(2,)`` [px] (the pen in drawing mode)."""

    @property
    def thumb_index_ratio(self) -> float:
        """Thumb-index distance divided by the palm size (dimensionless)."""
        return self.thumb_index_px / self.palm_size_px


def hand_pose(
    obs: HandObservation, width_px: int | None = None, height_px: int | None = None
) -> HandPose:
    """The pose of one observed hand, in a ``width_px`` x ``height_px`` screen.

    The screen defaults to the observation's image size; pass the operator screen size
    (``cfg.screen``) to get coordinates in the F_x x F_y frame of Eq. 1 whatever the camera.
    """
    w = obs.image_width_px if width_px is None else width_px
    h = obs.image_height_px if height_px is None else height_px
    lm = np.asarray(obs.landmarks_norm, dtype=float)
    if lm.ndim != 2 or lm.shape[0] != 21 or lm.shape[1] < 2 or not np.all(np.isfinite(lm[:, :2])):
        raise InputDataError(
            f"hand_pose needs 21 finite landmarks with x, y; got an array of shape {lm.shape}"
        )
    xy = lm[:, :2] * np.array([w, h], dtype=float)
    axis = xy[MIDDLE_MCP] - xy[WRIST]
    palm_size = float(np.hypot(*axis))
    if palm_size <= 1e-9:
        raise InputDataError("hand_pose: wrist and middle-finger MCP coincide; palm size is zero")
    return HandPose(
        palm_center_px=xy[list(_PALM)].mean(axis=0),
        palm_size_px=palm_size,
        roll_rad=float(np.arctan2(axis[0], -axis[1])),
        thumb_index_px=float(np.hypot(*(xy[INDEX_TIP] - xy[THUMB_TIP]))),
        index_tip_px=xy[INDEX_TIP].copy(),
    )
