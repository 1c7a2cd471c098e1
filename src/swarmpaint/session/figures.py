"""A figure drawn in formation mode becomes the formation (issue 12).

In formation mode a stroke drawn on the camera view, with the mouse or with the hand's figure
pen, is not a path to fly but a figure for the swarm to take: the drones spread evenly along it
(:func:`swarmpaint.swarm.contours.contour_slots`), every two at least the safety distance plus
its margin apart. The figure stands where it was drawn, upright in the plane the camera view
shows (x right, z up, through Eq. 1), at the depth of the formation now. A stroke whose ends
meet (within :data:`CLOSED_FRACTION` of its size) is a closed outline; otherwise the drones run
from one end to the other. With ``session.figure_fill`` a closed figure is filled instead: the
drones stand on a hexagonal lattice inside it, as wide apart as the area allows.

Nothing flies before the operator has seen how it comes out: :func:`offer_figure` gives the
slots and how many drones the figure could hold at the smallest safe spacing, the screen shows
them, and the operator flies it or discards it. A figure too small for the swarm is refused in
one line that says how many fit. Once flown the figure is a formation like the others: the hand
moves, turns and scales it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.session.formation_control import FormationPose, HandFormationMapper
from swarmpaint.swarm.contours import contour_slots, how_many_fit, make_contour
from swarmpaint.swarm.formations import Figure
from swarmpaint.swarm.safety import goal_bounds
from swarmpaint.trajectory.processing import screen_to_world

FloatArray = npt.NDArray[np.float64]

CLOSED_FRACTION = 0.15
"""A stroke whose ends are closer than this share of its larger side is a closed outline."""


@dataclass(frozen=True)
class FigureOffer:
    """A drawn figure with the swarm's slots on it, awaiting the operator's answer."""

    figure: Figure
    center_m: FloatArray
    spacing_m: float
    """Nearest two slots [m]: the figure flies at the size it was drawn."""
    slots_m: FloatArray
    fits: int
    """Drones the figure could hold at the smallest safe spacing."""
    points_px: FloatArray
    closed: bool
    source: str
    """``mouse`` or ``hand`` (formation mode's figure pen)."""
    outline_m: FloatArray
    """The drawn stroke in the world [m], closed when the figure is."""
    filled: bool
    """The drones fill the figure (``session.figure_fill``) rather than stand on its outline."""

    @property
    def label(self) -> str:
        """What the operator reads: how many drones it takes, and how many would fit."""
        return f"figure of {len(self.slots_m)} drones ({self.fits} fit)"

    def as_dict(self) -> dict[str, Any]:
        """The snapshot's ``path.suggestion`` (the screen shows it as it shows a fitted shape)."""
        n = len(self.slots_m)
        # the 3D view draws the figure: the drones' loop on an outline, the outline when filled
        loop = self.outline_m if self.filled else self.slots_m
        preview = np.vstack([loop, loop[:1]]) if self.closed else loop
        return {
            "kind": "figure",
            "label": self.label,
            "points_px": self.points_px,
            "corners_px": [],
            "closed": self.closed,
            "source": self.source,
            "preview_m": preview,
            "slots_m": self.slots_m,
            "fits": self.fits,
            "n_drones": n,
            "spacing_m": self.spacing_m,
        }


def offer_figure(
    points_px: npt.ArrayLike,
    cfg: Config,
    mapper: HandFormationMapper,
    depth_m: float,
    source: str,
) -> FigureOffer:
    """The figure of a stroke ``(m, 2)`` [screen px] drawn with ``source`` (mouse or hand) for
    the mapper's drones at depth ``depth_m``, placed where the mapper's clamp will fly it (a
    stroke drawn to the camera view's edge reaches the zone's edge, beyond the goal box);
    InputDataError when the swarm does not fit on it, or it does not fit the goal box."""
    n_drones = mapper.n_drones
    px = np.asarray(points_px, dtype=np.float64)
    world = screen_to_world(px, None, cfg.screen, cfg.zone)
    world[:, 1] = depth_m
    size_m = float(np.ptp(world, axis=0).max()) if len(world) else 0.0
    closed = bool(
        len(world) > 2 and np.linalg.norm(world[-1] - world[0]) < CLOSED_FRACTION * size_m
    )
    contour = make_contour(world, closed, "drawn figure")
    smallest_m = cfg.swarm.safety_distance_m + cfg.swarm.safety_margin_m
    fill = closed and cfg.session.figure_fill
    fits = how_many_fit(contour, smallest_m, fill)
    try:  # the swarm may fit where the count (exact only near its bound) says fewer do
        slots = contour_slots(contour, n_drones, smallest_m, fill)
    except InputDataError:
        raise InputDataError(
            f"it holds {fits} of the {n_drones} drones at {smallest_m:.2f} m apart: draw it larger, "
            "with fewer crossings"
        ) from None
    fits = max(fits, n_drones)
    figure, drawn_spacing_m = Figure.from_slots(slots, "figure")
    drawn_centre = slots.mean(axis=0)
    pose = mapper.clamp(FormationPose(drawn_centre, drawn_spacing_m, 0.0), figure)

    def placed(points_m: FloatArray) -> FloatArray:
        moved: FloatArray = (points_m - drawn_centre) * (
            pose.spacing_m / drawn_spacing_m
        ) + pose.center_m
        return moved

    slots, world = placed(slots), placed(world)
    _check_goal_box(slots, cfg)
    return FigureOffer(
        figure, pose.center_m, pose.spacing_m, slots, fits, px, closed, source, world, fill
    )


def _check_goal_box(slots_m: FloatArray, cfg: Config) -> None:
    """InputDataError when the figure, placed by the clamp, still leaves the goal box: larger
    than the box even at the safe spacing."""
    lo, hi = goal_bounds(cfg)
    low, high = slots_m.min(axis=0), slots_m.max(axis=0)
    if np.any(low < lo - 1e-9) or np.any(high > hi + 1e-9):
        size, room = high - low, hi - lo
        raise InputDataError(
            f"it is {size[0]:.2f} m wide and {size[2]:.2f} m high, more than the "
            f"{room[0]:.2f} m x {room[2]:.2f} m the geofence leaves for goals: draw it smaller"
        )
