"""Foxglove views of a session: a 3D scene and a log, built from the recorded messages.

Channels (Foxglove's own schemas, protobuf-encoded by ``foxglove-sdk``), the same live and in an
MCAP file, so ``docs/foxglove-layout.json`` shows either:

- ``/swarmpaint/scene`` (``foxglove.SceneUpdate``, frame ``world``: x right, y away from the
  operator, z up, metres): ``zone`` (the flight zone's edges and the geofence), ``drones``
  (a sphere per drone: blue airborne, grey on the ground, red withdrawn), ``trails`` (each
  drone's last :data:`TRAIL_S` seconds), ``targets`` (the commanded slot of each drone: the
  formation slots, the path slots), ``path`` (the centre path being flown) and ``hand`` (the
  operator's hand skeleton, its image mapped onto the operator's wall of the zone by Eq. 1 as
  the pen is, so the index tip sits where the drawn path goes);
- ``/swarmpaint/log`` (``foxglove.Log``): one line per command outcome (executed: info,
  refused / ignored / failsafe: warning).

Plottable numbers (fleet phase, minimum separation, gesture confidence) are fields of the JSON
channels themselves (:mod:`swarmpaint.app.recordings.messages`).
"""

from __future__ import annotations

from collections import deque

import numpy as np
import numpy.typing as npt
from foxglove.messages import (
    Color,
    CubePrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from swarmpaint.app.runtime import pick_hand
from swarmpaint.app.ticks import CommandOutcome
from swarmpaint.config import Config
from swarmpaint.perception.types import Frame
from swarmpaint.swarm.fleet import FleetState
from swarmpaint.swarm.safety import geofence_bounds
from swarmpaint.trajectory.types import TimedPath

FRAME_ID = "world"
TRAIL_S = 5.0
"""Length of each drone's trail in the scene [s]."""
DRONE_SIZE_M = 0.12
"""Diameter of a drone's sphere [m] (a Crazyflie is 0.092 m across)."""
HAND_BONES = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (5, 9), (9, 10), (10, 11), (11, 12),
    (9, 13), (13, 14), (14, 15), (15, 16),
    (13, 17), (0, 17), (17, 18), (18, 19), (19, 20),
)  # fmt: skip
"""MediaPipe's 21 hand landmarks joined as the bones of a hand."""

_BLUE = Color(r=0.2, g=0.45, b=1.0, a=1.0)
_GREY = Color(r=0.55, g=0.55, b=0.55, a=1.0)
_RED = Color(r=0.9, g=0.15, b=0.15, a=1.0)
_ZONE = Color(r=0.7, g=0.7, b=0.7, a=1.0)
_FENCE = Color(r=1.0, g=0.6, b=0.0, a=0.6)
_TARGET = Color(r=0.1, g=0.8, b=0.3, a=0.5)
_PATH = Color(r=1.0, g=0.85, b=0.1, a=1.0)
_HAND = Color(r=0.95, g=0.4, b=0.7, a=1.0)
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def timestamp(t_ns: int) -> Timestamp:
    """A Foxglove timestamp of ``t_ns`` nanoseconds."""
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def _pose(p: npt.NDArray[np.float64]) -> Pose:
    return Pose(
        position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])), orientation=_IDENTITY
    )


def _points(rows: npt.NDArray[np.float64]) -> list[Point3]:
    return [Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in rows]


def _lines(
    rows: npt.NDArray[np.float64], color: Color, kind: LinePrimitiveLineType, thickness: float
) -> LinePrimitive:
    return LinePrimitive(
        type=kind,
        pose=_pose(np.zeros(3)),
        thickness=thickness,
        scale_invariant=True,
        points=_points(rows),
        color=color,
    )


def box_edges(lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The 12 edges of the box ``lo``..``hi`` as 24 points (pairs, a line list)."""
    corners = np.array([[(hi if (i >> k) & 1 else lo)[k] for k in range(3)] for i in range(8)])
    pairs = [(i, i | 1 << k) for i in range(8) for k in range(3) if not (i >> k) & 1]
    return np.array([corners[j] for pair in pairs for j in pair])


class SceneBuilder:
    """Builds the scene of each fleet state; keeps the trails, the path and the latest hand."""

    def __init__(self, cfg: Config, trail_s: float = TRAIL_S, view_hz: float = 20.0) -> None:
        self.cfg = cfg
        self.trails: deque[npt.NDArray[np.float64]] = deque(maxlen=max(2, round(trail_s * view_hz)))
        self.path: TimedPath | None = None
        self.hand: npt.NDArray[np.float64] | None = None
        zone = cfg.zone
        lo = np.array([-zone.size_x_m / 2, -zone.size_y_m / 2, 0.0])
        hi = np.array([zone.size_x_m / 2, zone.size_y_m / 2, zone.size_z_m])
        fence_lo, fence_hi = geofence_bounds(zone)
        self._zone_edges = box_edges(lo, hi)
        self._fence_edges = box_edges(np.asarray(fence_lo), np.asarray(fence_hi))

    def take_frame(self, frame: Frame) -> None:
        """Keep the operator's hand of ``frame`` (the one the pipeline picks; none: no hand)."""
        hand = pick_hand(frame) if frame.hands else None
        if hand is None:
            self.hand = None
            return
        lm = np.asarray(hand.landmarks_norm, dtype=np.float64)
        if not np.all(np.isfinite(lm)):
            return
        zone = self.cfg.zone
        x = zone.size_x_m * (lm[:, 0] - 0.5)
        z = zone.size_z_m * (1.0 - lm[:, 1])
        y = np.full_like(x, -zone.size_y_m / 2)
        self.hand = np.column_stack([x, y, z])

    def scene(self, state: FleetState, t_ns: int) -> SceneUpdate:
        """The scene at ``state``; adds its positions to the trails."""
        positions = np.asarray(state.positions_m, dtype=np.float64)
        self.trails.append(positions.copy())
        stamp = timestamp(t_ns)
        entities = [
            self._entity("zone", stamp, lines=[
                _lines(self._zone_edges, _ZONE, LinePrimitiveLineType.LineList, 1.5),
                _lines(self._fence_edges, _FENCE, LinePrimitiveLineType.LineList, 1.0),
            ]),
            self._entity("drones", stamp, spheres=self._drones(state)),
            self._entity("targets", stamp, cubes=self._targets(state)),
            self._entity("trails", stamp, lines=self._trails()),
            self._entity("path", stamp, lines=self._path()),
            self._entity("hand", stamp, lines=self._hand()),
        ]  # fmt: skip
        return SceneUpdate(entities=entities)

    @staticmethod
    def _entity(
        name: str,
        stamp: Timestamp,
        lines: list[LinePrimitive] | None = None,
        spheres: list[SpherePrimitive] | None = None,
        cubes: list[CubePrimitive] | None = None,
    ) -> SceneEntity:
        return SceneEntity(
            timestamp=stamp,
            frame_id=FRAME_ID,
            id=name,
            lines=lines or [],
            spheres=spheres or [],
            cubes=cubes or [],
        )

    def _drones(self, state: FleetState) -> list[SpherePrimitive]:
        airborne = np.asarray(state.airborne, dtype=bool)
        withdrawn = (
            np.zeros_like(airborne) if state.withdrawn is None else np.asarray(state.withdrawn)
        )
        size = Vector3(x=DRONE_SIZE_M, y=DRONE_SIZE_M, z=DRONE_SIZE_M)
        return [
            SpherePrimitive(pose=_pose(p), size=size, color=_RED if w else _BLUE if a else _GREY)
            for p, a, w in zip(state.positions_m, airborne, withdrawn, strict=True)
        ]

    @staticmethod
    def _targets(state: FleetState) -> list[CubePrimitive]:
        size = Vector3(x=0.05, y=0.05, z=0.05)
        goals = np.asarray(state.goals_m, dtype=np.float64)
        return [CubePrimitive(pose=_pose(g), size=size, color=_TARGET) for g in goals]

    def _trails(self) -> list[LinePrimitive]:
        if len(self.trails) < 2:
            return []
        track = np.stack(self.trails, axis=1)  # (n, samples, 3)
        return [_lines(t, _BLUE, LinePrimitiveLineType.LineStrip, 1.0) for t in track]

    def _path(self) -> list[LinePrimitive]:
        if self.path is None:
            return []
        return [_lines(self.path.points_m, _PATH, LinePrimitiveLineType.LineStrip, 2.0)]

    def _hand(self) -> list[LinePrimitive]:
        if self.hand is None:
            return []
        bones = np.array([self.hand[j] for pair in HAND_BONES for j in pair])
        return [_lines(bones, _HAND, LinePrimitiveLineType.LineList, 2.0)]


def log_line(outcome: CommandOutcome, t_ns: int) -> Log:
    """The ``/swarmpaint/log`` line of a command outcome."""
    if outcome.accepted:
        text = f"{outcome.name} ({outcome.source}) -> {outcome.mode} mode"
        level = LogLevel.Info
    else:
        text = f"{outcome.status}: {outcome.reason or outcome.name}"
        level = LogLevel.Warning
    return Log(timestamp=timestamp(t_ns), level=level, message=text, name="session")
