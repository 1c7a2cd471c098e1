"""The hand drives a formation: pose to centre, spacing and rotation, smoothed and clamped.

Paper III.A and Eq. 1 (with up as up, see :mod:`swarmpaint.trajectory.processing`):

- palm centre ``(x_px, y_px)`` -> formation centre ``x_m = L_x (x/F_x - 1/2)``,
  ``z_m = L_z (1 - y/F_y)``; palm size -> depth ``y_m = L_y (palm/palm_max - 1/2)``;
- thumb-index distance / palm size, from ``session.pinch_min_ratio`` to ``pinch_max_ratio``
  -> spacing from ``session.min_spacing_m`` to ``max_spacing_m`` (linear, clipped);
- hand roll -> rotation ``-roll`` (leaning the hand to the left of the screen turns the
  formation counter-clockwise seen from above), clipped to ``session.max_rotation_rad``.

Each target is smoothed by a first-order low pass with time constant ``session.pose_smoothing_s``
and then clamped: spacing to the allowed range and to what fits in the geofence, the centre so
that every slot of the formation stays inside the geofence and at least ``session.min_height_m``
above the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError
from swarmpaint.gestures.pose import HandPose
from swarmpaint.swarm.formations import Figure, Layout, formation_slots
from swarmpaint.swarm.safety import goal_bounds
from swarmpaint.trajectory.processing import screen_to_world

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FormationPose:
    """Where a formation is: centre ``(3,)`` [m], neighbour spacing [m], rotation [rad]."""

    center_m: FloatArray
    spacing_m: float
    rotation_rad: float


class HandFormationMapper:
    """Turns hand poses into smoothed, clamped formation poses for ``n_drones`` in ``shape``."""

    def __init__(self, cfg: Config, n_drones: int) -> None:
        self.cfg = cfg
        self.n_drones = n_drones
        self._pose: FormationPose | None = None
        self._t_s: float | None = None

    def check(self) -> None:
        """Raise :class:`ConfigError` when the spacing range is unsafe or empty."""
        s = self.cfg.session
        safety = self.cfg.swarm.safety_distance_m
        if s.min_spacing_m < safety:
            raise ConfigError(
                f"session.min_spacing_m = {s.min_spacing_m} is below swarm.safety_distance_m = "
                f"{safety}: the hand could squeeze drones closer than is safe"
            )
        if s.max_spacing_m < s.min_spacing_m:
            raise ConfigError(
                f"session.max_spacing_m = {s.max_spacing_m} is below session.min_spacing_m = "
                f"{s.min_spacing_m}"
            )

    @property
    def pose(self) -> FormationPose | None:
        """The current (smoothed, clamped) pose, None before :meth:`reset`."""
        return self._pose

    def reset(self, pose: FormationPose, t_s: float | None = None) -> None:
        """Start smoothing from ``pose`` (e.g. where the formation is now)."""
        self._pose = pose
        self._t_s = t_s

    def target(self, hand: HandPose) -> FormationPose:
        """The raw (unsmoothed, unclamped) formation pose the hand asks for."""
        cfg, s = self.cfg, self.cfg.session
        center = screen_to_world(
            hand.palm_center_px[None, :], np.array([hand.palm_size_px]), cfg.screen, cfg.zone
        )[0]
        spacing = float(
            np.interp(
                hand.thumb_index_ratio,
                [s.pinch_min_ratio, max(s.pinch_max_ratio, s.pinch_min_ratio + 1e-9)],
                [s.min_spacing_m, s.max_spacing_m],
            )
        )
        rotation = float(np.clip(-hand.roll_rad, -s.max_rotation_rad, s.max_rotation_rad))
        return FormationPose(center, spacing, rotation)

    def update(self, hand: HandPose, t_s: float, shape: Layout) -> FormationPose:
        """Move the smoothed pose towards the hand's target at ``t_s``; returns it clamped."""
        goal = self.target(hand)
        if self._pose is None or self._t_s is None:
            blended = goal
        else:
            tau = self.cfg.session.pose_smoothing_s
            dt = max(t_s - self._t_s, 0.0)
            a = 1.0 if tau <= 0 else 1.0 - math.exp(-dt / tau)
            p = self._pose
            blended = FormationPose(
                p.center_m + a * (goal.center_m - p.center_m),
                p.spacing_m + a * (goal.spacing_m - p.spacing_m),
                p.rotation_rad + a * (goal.rotation_rad - p.rotation_rad),
            )
        self._pose = self.clamp(blended, shape)
        self._t_s = t_s
        return self._pose

    def clamp(self, pose: FormationPose, shape: Layout) -> FormationPose:
        """``pose`` with spacing in range and every slot inside the geofence (see module doc)."""
        s = self.cfg.session
        lo, hi = goal_bounds(self.cfg)
        lo = np.array([lo[0], lo[1], max(lo[2], s.min_height_m)])
        unit = formation_slots(shape, self.n_drones, np.zeros(3), 1.0, pose.rotation_rad)
        reach_lo, reach_hi = unit.min(axis=0), unit.max(axis=0)
        extent = np.maximum(reach_hi - reach_lo, 1e-12)
        fit = float(np.min((hi - lo) / extent))  # a flat shape has no height to fit
        smallest, largest = s.min_spacing_m, s.max_spacing_m
        if isinstance(shape, Figure):  # drawn at the safe spacing or wider: keep its size
            swarm = self.cfg.swarm
            smallest = min(smallest, swarm.safety_distance_m + swarm.safety_margin_m)
            largest = max(largest, pose.spacing_m)
        spacing = float(np.clip(pose.spacing_m, smallest, max(largest, smallest)))
        spacing = max(min(spacing, fit), smallest)
        c_lo, c_hi = lo - spacing * reach_lo, hi - spacing * reach_hi
        center = np.where(c_lo <= c_hi, np.clip(pose.center_m, c_lo, c_hi), (c_lo + c_hi) / 2.0)
        return FormationPose(center, spacing, pose.rotation_rad)
