"""From a drawn path in screen pixels to a timed path the swarm can fly (paper III.C, Eq. 1).

The pipeline of :func:`process_path`:

1. check the samples (:func:`validate_drawn`): at least two, finite, strictly increasing time,
   on the screen, palm size positive;
2. smooth them in pixels with the chosen method (:func:`smooth`, see :mod:`.filters`);
3. map pixels to metres by Eq. 1 with up as up (:func:`screen_to_world`)::

       x_m = L_x (x_px / F_x - 1/2)
       y_m = L_y (palm_px / palm_max_px - 1/2)      (0 without a palm size)
       z_m = L_z (1 - y_px / F_y)                   (the paper prints L_z y / F_y: image y grows
                                                     downwards, so that would put the top at the floor)

4. clamp into the geofence (the zone inset by its margin) inset again by the braking distance at the
   path's speed (:func:`braking_inset_m`: ``v^2 / (2 a)`` with the acceleration limit
   ``swarm.max_accel_mps2``, plus ``swarm.goal_margin_m``), so that drones flying a stroke into a
   wall at ``trajectory.speed_mps`` stop before the fence (:func:`clamp_to_geofence`);
5. resample at equal arc-length spacing ``trajectory.spacing_m`` keeping both ends
   (:func:`resample_uniform`); resampling in metres after clamping keeps the spacing exact in the
   frame the drones fly in (the screen's pixels are not square in metres);
6. time each point by the distance flown at ``trajectory.speed_mps`` from ``t = 0``
   (:func:`time_by_distance`).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from swarmpaint.config import SMOOTHERS, Config, ScreenConfig, TrajectoryConfig, ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.trajectory import filters
from swarmpaint.trajectory.filters import arc_length as arc_length
from swarmpaint.trajectory.types import TimedPath

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

METHODS: tuple[str, ...] = SMOOTHERS
"""Smoother names accepted by :func:`smooth` (``trajectory.method`` in the configuration)."""

RECOMMENDED_METHOD = "arc"
"""The default smoother: beats the paper's on every shape of ``swarmpaint bench tracing`` for hand,
fast hand and mouse input, keeps the drawn ends and does not overshoot fast corners."""


def _where(i: int, line_numbers: Sequence[int] | None) -> str:
    return f"line {line_numbers[i]}" if line_numbers is not None else f"point {i}"


def validate_drawn(
    t_s: npt.ArrayLike,
    points_px: npt.ArrayLike,
    palm_px: npt.ArrayLike | None,
    screen: ScreenConfig,
    line_numbers: Sequence[int] | None = None,
) -> tuple[Array, Array, Array | None]:
    """Checked float copies of a drawn path; :class:`InputDataError` names the first bad sample.

    ``line_numbers`` (the file line of each sample, as read from a CSV) makes messages name the
    line instead of the sample index.
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(points_px, dtype=np.float64)
    if t.ndim != 1 or p.shape != (t.size, 2):
        raise InputDataError(
            f"a drawn path needs t_s (n,) and points_px (n, 2), got {t.shape}, {p.shape}"
        )
    if t.size < 2:
        raise InputDataError(
            f"a drawn path needs at least 2 points, got {t.size}: draw a longer path"
        )
    palm = None if palm_px is None else np.asarray(palm_px, dtype=np.float64)
    if palm is not None and palm.shape != t.shape:
        raise InputDataError(f"palm_px must have shape {t.shape}, got {palm.shape}")
    columns = [("t_s", t), ("x_px", p[:, 0]), ("y_px", p[:, 1])]
    columns += [("palm_px", palm)] if palm is not None else []
    for name, col in columns:
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise InputDataError(
                f"{_where(int(bad[0]), line_numbers)}: {name} is not a finite number"
            )
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputDataError(
            f"{_where(i, line_numbers)}: t_s = {t[i]} does not increase (previous {t[i - 1]}); "
            "times must increase strictly"
        )
    _check_on_screen(p, palm, screen, line_numbers)
    return t, p, palm


def _check_on_screen(
    p: Array, palm: Array | None, screen: ScreenConfig, line_numbers: Sequence[int] | None
) -> None:
    off = np.flatnonzero(
        (p[:, 0] < 0) | (p[:, 0] > screen.width_px) | (p[:, 1] < 0) | (p[:, 1] > screen.height_px)
    )
    if off.size:
        i = int(off[0])
        raise InputDataError(
            f"{_where(i, line_numbers)}: point ({p[i, 0]}, {p[i, 1]}) px is off the "
            f"{screen.width_px} x {screen.height_px} px screen"
        )
    if palm is not None:
        largest_px = max(screen.width_px, screen.height_px)
        bad = np.flatnonzero((palm <= 0) | (palm > largest_px))
        if bad.size:
            i = int(bad[0])
            raise InputDataError(
                f"{_where(i, line_numbers)}: palm_px = {palm[i]:g} must be positive and at most "
                f"the screen's {largest_px} px"
            )


def smooth(points_px: Array, t_s: Array, method: str, cfg: TrajectoryConfig) -> Array:
    """Smooth drawn samples ``(n, k)`` (k = 2, or 3 with the palm size) taken at ``t_s`` ``(n,)``."""
    values = np.asarray(points_px, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    if method == "arc":
        return filters.arc(values, t, cfg.arc_sigma_px)
    if method == "paper":
        return filters.alpha_beta(values, t, cfg.alpha)
    if method == "one_euro":
        return filters.one_euro(values, t, cfg.one_euro_min_cutoff_hz, cfg.one_euro_beta)
    if method == "savgol":
        return filters.savgol(values, t, cfg.cutoff_hz)
    if method == "spline":
        return filters.spline(values, t, cfg.cutoff_hz)
    if method == "corner":
        return filters.corner(values, t, cfg.cutoff_hz, np.deg2rad(cfg.corner_angle_deg))
    if method == "none":
        return values.copy()
    raise InputDataError(f"unknown smoothing method {method!r}; choose one of {', '.join(METHODS)}")


def _smooth_strokes(
    values: Array,
    t: Array,
    method: str,
    cfg: TrajectoryConfig,
    starts: Sequence[int] | None,
    exact: Sequence[int] = (),
) -> Array:
    bounds = sorted({0, len(t), *(int(i) for i in (starts or ()) if 0 < int(i) < len(t))})
    kept = {int(i) for i in exact}
    pieces = [
        smooth(values[a:b], t[a:b], method, cfg) if b - a >= 2 and a not in kept else values[a:b]
        for a, b in itertools.pairwise(bounds)
    ]
    return np.concatenate(pieces)


def resample_uniform(points: Array, spacing: float) -> Array:
    """Points ``(m, k)`` at equal arc-length steps along ``points`` ``(n, k)``, both ends kept.

    The step is the total length divided by ``round(length / spacing)`` (at least one step), so it
    is within half a step of ``spacing``. A polyline of zero length gives its single point.
    """
    p: Array = np.asarray(points, dtype=np.float64)
    if spacing <= 0 or not np.isfinite(spacing):
        raise InputDataError(f"resampling spacing must be a positive number, got {spacing}")
    s = arc_length(p)
    keep = np.concatenate([[True], np.diff(s) > 0])
    p, s = p[keep], s[keep]
    if s[-1] <= 0:
        return p[:1].copy()
    steps = max(1, round(s[-1] / spacing))
    targets = np.linspace(0.0, s[-1], steps + 1)
    return np.column_stack([np.interp(targets, s, col) for col in p.T])


def screen_to_world(
    points_px: Array, palm_px: Array | None, screen: ScreenConfig, zone: ZoneConfig
) -> Array:
    """Eq. 1 with up as up: screen pixels ``(n, 2)`` and palm sizes ``(n,)`` to metres ``(n, 3)``."""
    p = np.asarray(points_px, dtype=np.float64)
    x = zone.size_x_m * (p[:, 0] / screen.width_px - 0.5)
    z = zone.size_z_m * (1.0 - p[:, 1] / screen.height_px)
    if palm_px is None:
        y = np.zeros_like(x)
    else:
        y = zone.size_y_m * (np.asarray(palm_px, dtype=np.float64) / screen.palm_max_px - 0.5)
    return np.column_stack([x, y, z])


def world_to_screen(points_m: Array, screen: ScreenConfig, zone: ZoneConfig) -> tuple[Array, Array]:
    """Inverse of :func:`screen_to_world`: metres ``(n, 3)`` to pixels ``(n, 2)`` and palm ``(n,)``."""
    p = np.asarray(points_m, dtype=np.float64)
    x_px = screen.width_px * (p[:, 0] / zone.size_x_m + 0.5)
    y_px = screen.height_px * (1.0 - p[:, 2] / zone.size_z_m)
    palm_px = screen.palm_max_px * (p[:, 1] / zone.size_y_m + 0.5)
    return np.column_stack([x_px, y_px]), palm_px


def geofence_box(zone: ZoneConfig) -> tuple[Array, Array]:
    """Lower and upper corners ``(3,)`` of the zone inset by its margin (floor centre at 0)."""
    half = np.array([zone.size_x_m, zone.size_y_m, 0.0]) / 2.0
    lo = np.array([-half[0], -half[1], 0.0]) + zone.margin_m
    hi = np.array([half[0], half[1], zone.size_z_m]) - zone.margin_m
    return lo, hi


def braking_inset_m(cfg: Config, speed_mps: float) -> float:
    """How far inside the geofence a goal moving at ``speed_mps`` must stay [m].

    ``v^2 / (2 a)``, the distance a drone flying at ``v`` needs to stop at the acceleration limit
    ``a = swarm.max_accel_mps2``, plus ``swarm.goal_margin_m`` for the drone's own tracking error
    and gusts, so that a drone hovering at (or braking towards) its goal is never on the fence.
    """
    return float(speed_mps) ** 2 / (2.0 * cfg.swarm.max_accel_mps2) + cfg.swarm.goal_margin_m


def inset_box(lo: Array, hi: Array, inset_m: float) -> tuple[Array, Array]:
    """The box ``lo..hi`` shrunk by ``inset_m`` on every side, never past its own centre."""
    shrink = np.minimum(inset_m, (hi - lo) / 2.0)
    return lo + shrink, hi - shrink


def clamp_to_geofence(points_m: Array, zone: ZoneConfig, inset_m: float = 0.0) -> Array:
    """Points ``(n, 3)`` moved to the nearest place inside the geofence shrunk by ``inset_m``."""
    lo, hi = inset_box(*geofence_box(zone), inset_m)
    return np.clip(points_m, lo, hi)


def time_by_distance(points_m: Array, speed_mps: float, start_s: float = 0.0) -> Array:
    """Time of each point ``(n,)`` when flown at ``speed_mps`` from ``start_s``."""
    return start_s + arc_length(points_m) / speed_mps


def process_path(
    t_s: npt.ArrayLike,
    points_px: npt.ArrayLike,
    palm_px: npt.ArrayLike | None,
    cfg: Config,
    method: str | None = None,
    stroke_starts: Sequence[int] | None = None,
    exact_starts: Sequence[int] = (),
) -> TimedPath:
    """The whole pipeline (module docstring) with ``method`` or ``cfg.trajectory.method``.

    ``stroke_starts`` (sample indices where a new pen-down stroke begins, e.g.
    :attr:`DrawnPath.stroke_starts`) smooths each stroke on its own, so the straight pen-up hop
    between strokes does not bend their ends; the drones fly the hop as a straight line.
    The strokes that begin at ``exact_starts`` (a subset of ``stroke_starts``, e.g. fitted shapes,
    :attr:`DrawnPath.exact_starts`) are not smoothed: they are flown as they are.
    """
    t, p, palm = validate_drawn(t_s, points_px, palm_px, cfg.screen)
    name = method or cfg.trajectory.method
    values = p if palm is None else np.column_stack([p, palm])
    smoothed = _smooth_strokes(values, t, name, cfg.trajectory, stroke_starts, exact_starts)
    palm_s = None if palm is None else np.maximum(smoothed[:, 2], 0.0)
    world = clamp_to_geofence(
        screen_to_world(smoothed[:, :2], palm_s, cfg.screen, cfg.zone),
        cfg.zone,
        braking_inset_m(cfg, cfg.trajectory.speed_mps),
    )
    points = resample_uniform(world, cfg.trajectory.spacing_m)
    if len(points) < 2:
        raise InputDataError(
            "the drawn path has no length after smoothing and clamping to the flight zone: "
            "draw a path that moves"
        )
    log.debug("processed %d samples into %d points with %s", len(t), len(points), name)
    return TimedPath(t_s=time_by_distance(points, cfg.trajectory.speed_mps), points_m=points)
