"""The scripted mission of ``swarmpaint fly``, in the simulator or on Crazyflies (paper III.A-III.E).

Take off, fly a 1 m square, circle or triangle as a grid formation (its centre on the shape), change
to a formation of that shape, land: the whole stack end to end without a hand. :func:`fit_zone`
grows the flight zone to hold the drones; :class:`LiveView` shows the flight from above.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint import config
from swarmpaint.app.backends import make_backend
from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, FlightError
from swarmpaint.experiments.report import MissionRecord, MissionRecorder, kept_on_failure
from swarmpaint.swarm.fleet import (
    MIN_JERK_PEAK_SPEED,
    TRANSITION_SPEED_SHARE,
    Fleet,
    FleetPhase,
    FleetState,
)
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.layout import floor_grid

FloatArray = npt.NDArray[np.float64]
log = logging.getLogger(__name__)

PATH_SHAPES = (Shape.SQUARE, Shape.CIRCLE, Shape.TRIANGLE)
"""The 1 m shapes a mission can fly (the choices of ``swarmpaint fly --shape``)."""
PATH_FORMATION = Shape.GRID
SHAPE_SIZE_M = 1.0
ZONE_SLACK_M = 0.4
MAX_ZONE_M = 1000.0
HOLD_FORMATION_S = 1.0

MISSION_PHASES = ("take_off", "follow_path", "formation", "land")


class _SwarmLostError(Exception):
    """Every drone was lost: no mission phase is left to fly."""


def fly_mission(
    cfg: Config,
    n: int,
    shape: str,
    seed: int = 0,
    on_tick: Callable[[FleetState], None] | None = None,
) -> tuple[MissionRecord, Config]:
    """Fly the scripted mission for ``n`` drones; returns its record and the config flown.

    In the simulator the zone grows to fit the drones (:func:`fit_zone`); real drones fly in the
    configured zone, their geofence.
    """
    if cfg.vehicle.backend == "simulator":
        cfg = fit_zone(cfg, n, Shape(shape))
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    recorder = MissionRecorder(cfg.swarm.safety_distance_m, cfg.zone)
    backend = make_backend(cfg, n, seed=seed)

    def tick(fleet: Fleet) -> None:
        state = fleet.step(dt_s)
        recorder.record(state)
        if on_tick is not None:
            on_tick(state)

    def until(fleet: Fleet, done: Callable[[], bool], what: str, timeout_s: float) -> None:
        for _ in range(math.ceil(timeout_s / dt_s)):
            lost = fleet.state.withdrawn
            if lost is not None and lost.all():  # before done(): the landing it starts is no end
                log.error(
                    "mission stopped in phase %s: every drone was lost (no state from any of "
                    "them); each one's setpoint timeout lands it: check the links",
                    what,
                )
                raise _SwarmLostError
            if done():
                recorder.completed(what)
                return
            tick(fleet)
        raise FlightError(
            f"mission phase {what} did not finish within {timeout_s:.0f} s of flight (a drone "
            "kept from its goal?); the swarm landed: see the log's warnings, or fly fewer drones"
        )

    # every drone lost: the record says how far the mission came
    with (
        kept_on_failure(recorder),
        Fleet(backend, cfg) as fleet,
        contextlib.suppress(_SwarmLostError),
    ):
        _phases(fleet, cfg, shape, recorder, until)
    return recorder.finish(), cfg


def _phases(
    fleet: Fleet,
    cfg: Config,
    shape: str,
    recorder: MissionRecorder,
    until: Callable[[Fleet, Callable[[], bool], str, float], None],
) -> None:
    """Take off, follow the shape's path, form the shape, land."""
    height_m = cfg.swarm.takeoff_height_m
    recorder.record(fleet.state)
    fleet.take_off(height_m)
    until(fleet, lambda: fleet.is_idle, "take_off", 60.0)
    path = shape_path(Shape(shape), height_m, cfg.trajectory.speed_mps)
    fleet.follow_path(path, PATH_FORMATION, cfg.swarm.spacing_m)
    until(
        fleet,
        lambda: fleet.phase is not FleetPhase.FOLLOWING_PATH,
        "follow_path",
        120.0 + 2 * path.duration_s + crossing_s(cfg),
    )
    fleet.go_to_formation(shape, np.array([0.0, 0.0, height_m]), cfg.swarm.spacing_m)
    hold_until = [math.inf]

    def formed() -> bool:
        if fleet.is_idle and math.isinf(hold_until[0]):
            hold_until[0] = fleet.state.time_s + HOLD_FORMATION_S
        return fleet.state.time_s >= hold_until[0]

    until(fleet, formed, "formation", 180.0 + 3.0 * crossing_s(cfg))
    fleet.land()
    until(fleet, lambda: fleet.phase is FleetPhase.LANDED, "land", 60.0)


def crossing_s(cfg: Config) -> float:
    """Seconds a drone takes across the zone's diagonal in a synchronized transition: the
    phases that move the swarm get that much more time, so a zone grown for a thousand drones
    (150 m) gets minutes more than one for three."""
    diagonal_m = math.hypot(cfg.zone.size_x_m, cfg.zone.size_y_m, cfg.zone.size_z_m)
    peak_mps = TRANSITION_SPEED_SHARE * cfg.swarm.max_speed_mps
    return MIN_JERK_PEAK_SPEED * diagonal_m / peak_mps


def shape_path(shape: Shape, height_m: float, speed_mps: float, step_m: float = 0.02) -> TimedPath:
    """A closed 1 m square, circle (diameter) or equilateral triangle (side) at ``height_m``,
    centred on the zone's vertical axis, points ``step_m`` apart, timed at ``speed_mps``."""
    corners: FloatArray
    if shape is Shape.CIRCLE:
        perimeter_m = math.pi * SHAPE_SIZE_M
        angle = np.linspace(0.0, 2 * math.pi, math.ceil(perimeter_m / step_m) + 1)
        xy = 0.5 * SHAPE_SIZE_M * np.column_stack([np.cos(angle), np.sin(angle)])
    else:
        if shape is Shape.SQUARE:
            corners = (
                0.5 * SHAPE_SIZE_M * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1.0]])
            )
        elif shape is Shape.TRIANGLE:
            half, h = SHAPE_SIZE_M / 2, SHAPE_SIZE_M * math.sqrt(3) / 2
            corners = np.array([[-half, -h / 3], [half, -h / 3], [0.0, 2 * h / 3], [-half, -h / 3]])
        else:
            raise ConfigError(
                f"no 1 m path for shape {shape}; choose one of {', '.join(PATH_SHAPES)}"
            )
        xy = _densify(corners, step_m)
    points = np.column_stack([xy, np.full(len(xy), height_m)])
    distance_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return TimedPath(distance_m / speed_mps, points)


def fit_zone(cfg: Config, n: int, shape: Shape) -> Config:
    """``cfg`` with its zone enlarged (never shrunk) so the start grid, the path formation and the
    final formation fit inside the geofence; ConfigError when that needs more than 1000 m."""
    spacing = cfg.swarm.spacing_m
    path_slots = formation_slots(PATH_FORMATION, n, np.zeros(3), spacing)
    final_slots = formation_slots(shape, n, np.zeros(3), spacing)
    big = config.ZoneConfig(size_x_m=MAX_ZONE_M, size_y_m=MAX_ZONE_M)
    floor = floor_grid(n, big, cfg.vehicle.floor_spacing_m)
    half_m = max(
        float(np.abs(floor[:, :2]).max()),
        float(np.abs(path_slots[:, :2]).max()) + SHAPE_SIZE_M / 2,
        float(np.abs(final_slots[:, :2]).max()),
    )
    size_m = math.ceil(2 * (half_m + cfg.zone.margin_m + ZONE_SLACK_M) * 10) / 10
    if size_m > MAX_ZONE_M:
        raise ConfigError(
            f"{n} drones in a {shape} formation at {spacing} m spacing need a {size_m:.0f} m wide "
            f"zone, more than {MAX_ZONE_M:.0f} m: use fewer drones or a smaller swarm.spacing_m"
        )
    zone = cfg.zone
    return cfg.replace(
        "zone", size_x_m=max(zone.size_x_m, size_m), size_y_m=max(zone.size_y_m, size_m)
    )


def _densify(corners: FloatArray, step_m: float) -> FloatArray:
    pieces = []
    for a, b in itertools.pairwise(corners):
        count = max(1, math.ceil(float(np.linalg.norm(b - a)) / step_m))
        pieces.append(a + (b - a) * np.linspace(0.0, 1.0, count, endpoint=False)[:, None])
    pieces.append(corners[-1:])
    return np.concatenate(pieces)


class LiveView:
    """A matplotlib window with the drones seen from above, refreshed about 10 times a second."""

    def __init__(self) -> None:
        self._next_s = 0.0
        self._artist: Any = None

    def update(self, state: FleetState) -> None:
        import matplotlib.pyplot as plt

        if state.time_s < self._next_s:
            return
        self._next_s = state.time_s + 0.1
        if self._artist is None:
            plt.ion()
            _, ax = plt.subplots(figsize=(6, 6))
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            span = float(np.abs(state.positions_m[:, :2]).max()) + 1.5
            ax.set_xlim(-span, span)
            ax.set_ylim(-span, span)
            self._artist = ax.scatter(state.positions_m[:, 0], state.positions_m[:, 1], s=20)
            self._title = ax.set_title("")
        self._artist.set_offsets(state.positions_m[:, :2])
        self._title.set_text(f"t = {state.time_s:.1f} s  {state.phase.value}")
        plt.pause(0.001)
