"""A fleet that flies a keyframed show as its formation, posed live by hand (issue 12).

:class:`ShowFleet` is a :class:`~swarmpaint.swarm.fleet.Fleet` whose formation is a validated
:class:`~swarmpaint.swarm.shows.ShowPlan` instead of a built-in shape, so the operator session
drives it unchanged: :meth:`ShowFleet.go_to_formation` starts the show (the shape it names is
ignored), :meth:`ShowFleet.set_formation_pose` moves, turns and scales the whole show, and
hover, follow_path, land and emergency_land end it. The pose is relative to the first one the
session sends: the show starts where its file puts it, then moves by the change of centre, turns
by the change of rotation and scales by the ratio of spacings.

Each tick, every drone's goal is ``c + k R(theta) p(t)`` and its goal velocity ``k R(theta)
p'(t)``, with ``p(t)`` its offset in the show at show time ``t`` (:meth:`ShowPlan.offsets_at`),
``c`` the show origin moved by the pose, ``k`` the scale and ``R`` the turn about the vertical
axis; the same potential-field controller and safety filter as every formation fly them. First
the drones fly from where they are to the first keyframe (assigned by least squared travel, on
synchronized straight lines timed like the fleet's own transitions), then the show clock runs.

What keeps hand control safe:

* the scale stays between ``(safety distance + margin) / smallest keyframe gap`` and the largest
  factor at which the show's peak speed and acceleration stay within
  TRANSITION_SPEED_SHARE of the limits;
* the centre stays where the whole show (every keyframe, scaled, at any rotation) is inside the
  goal box;
* the flown pose follows the requested one at a bounded rate: moving, turning and scaling add at
  most POSE_SPEED_SHARE of ``swarm.max_speed_mps`` to any drone's speed.

Each tick the show's goals go to the fleet through :meth:`Fleet._steer`, the hook for a
subclass that moves the formation itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import FlightError
from swarmpaint.swarm.assignment import UNTANGLE_WITHIN_M, assign_slots, untangle
from swarmpaint.swarm.fleet import (
    MIN_JERK_PEAK_ACCEL,
    MIN_JERK_PEAK_SPEED,
    TRANSITION_SPEED_SHARE,
    Fleet,
    FleetPhase,
    FleetState,
)
from swarmpaint.swarm.formations import Layout, Shape
from swarmpaint.swarm.safety import goal_bounds, min_separation_m
from swarmpaint.swarm.shows import ShowPlan, min_jerk
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.backend import VehicleBackend

FloatArray = npt.NDArray[np.float64]

POSE_SPEED_SHARE = 0.2
"""Share of ``swarm.max_speed_mps`` that moving, turning and scaling the show may add."""


@dataclass(frozen=True)
class ShowPose:
    """Where the show is: its origin ``(3,)`` [m; world frame], scale [x] and turn [rad]."""

    center_m: FloatArray
    scale: float
    rotation_rad: float


@dataclass(frozen=True)
class _Approach:
    """From the drones' positions to the first keyframe: offsets in the show frame."""

    starts: FloatArray
    goals: FloatArray
    started_s: float
    duration_s: float


class ShowFleet(Fleet):
    """A :class:`Fleet` whose formation is the show ``plan`` (module docstring)."""

    def __init__(self, backend: VehicleBackend, cfg: Config, plan: ShowPlan) -> None:
        super().__init__(backend, cfg)
        if plan.n_drones != backend.n_drones:
            raise FlightError(
                f"the show is planned for {plan.n_drones} drones, the fleet has "
                f"{backend.n_drones}: plan it for the fleet's drones"
            )
        self.plan = plan
        self._running = False
        self._approach: _Approach | None = None
        self._show_started_s = math.nan
        self._pose = ShowPose(plan.origin_m, 1.0, 0.0)
        self._wanted = self._pose
        self._reference: tuple[FloatArray, float, float] | None = None
        self._scale_range = _scale_range(plan, cfg)

    def __enter__(self) -> ShowFleet:
        self.open()
        return self

    @property
    def is_idle(self) -> bool:
        """False while the show runs to its end; then as :attr:`Fleet.is_idle`."""
        if self._running and self._phase is FleetPhase.FORMATION:
            t_s = self.show_time_s
            if t_s is None or t_s < self.plan.end_s:
                return False
        return super().is_idle

    @property
    def show_time_s(self) -> float | None:
        """Show time [s] now (None before the show clock runs: not started or approaching)."""
        if not self._running or self._approach is not None:
            return None
        return self.plan.start_s + self.state.time_s - self._show_started_s

    @property
    def show_done(self) -> bool:
        """True once the last keyframe's hold is over and every drone has reached its slot."""
        t_s = self.show_time_s
        return t_s is not None and t_s >= self.plan.end_s and super().is_idle

    @property
    def pose(self) -> ShowPose:
        """The pose flown now (it follows the requested one at a bounded rate)."""
        return self._pose

    def go_to_formation(
        self,
        shape: Layout | str,
        center_m: npt.ArrayLike,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
    ) -> None:
        """Start the show (or, while it runs, pose it); ``shape`` is ignored: the show decides."""
        self._require(
            "start the show", FleetPhase.HOVERING, FleetPhase.FOLLOWING_PATH, FleetPhase.FORMATION
        )
        if self._running:
            self.set_formation_pose(center_m, spacing_m, rotation_rad)
            return
        spacing = self._cfg.swarm.spacing_m if spacing_m is None else float(spacing_m)
        self._reference = (np.asarray(center_m, dtype=np.float64).reshape(3), spacing, rotation_rad)
        self._pose = self._wanted = self._clamped(ShowPose(self.plan.origin_m, 1.0, 0.0))
        self._start_approach()
        self._running = True
        self._set_phase(FleetPhase.FORMATION)

    def set_formation_pose(
        self,
        center_m: npt.ArrayLike,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
        shape: Layout | str | None = None,
    ) -> None:
        """Move, turn and scale the show relative to the pose it started with (module docstring)."""
        self._require("set the show's pose", FleetPhase.FORMATION)
        assert self._reference is not None
        centre0, spacing0, rotation0 = self._reference
        spacing = spacing0 if spacing_m is None else float(spacing_m)
        centre = np.asarray(center_m, dtype=np.float64).reshape(3)
        wanted = ShowPose(
            self.plan.origin_m + centre - centre0,
            spacing / spacing0 if spacing0 > 0 else 1.0,
            float(rotation_rad) - rotation0,
        )
        self._wanted = self._clamped(wanted)

    def hover(self) -> None:
        """End the show and hold every drone where it is."""
        self._running = False
        super().hover()

    def land(self) -> None:
        """End the show and land."""
        self._running = False
        super().land()

    def emergency_land(self) -> None:
        """End the show and land every drone now."""
        self._running = False
        super().emergency_land()

    def follow_path(
        self,
        path: TimedPath,
        shape: Shape | str | None = Shape.LINE,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
    ) -> None:
        """End the show and follow ``path`` as :meth:`Fleet.follow_path` does."""
        self._running = False
        super().follow_path(path, shape, spacing_m, rotation_rad)

    def step(self, dt_s: float) -> FleetState:
        """One control tick; while the show runs, its goals at the end of the tick first."""
        if self._running and self._phase is FleetPhase.FORMATION:
            self._follow_pose(dt_s)
            offsets, velocities = self._offsets_at(self._backend.state().time_s + dt_s)
            turn = _turn(self._pose.rotation_rad) * self._pose.scale
            self._steer(self._pose.center_m + offsets @ turn.T, velocities @ turn.T)
        return super().step(dt_s)

    def _offsets_at(self, now_s: float) -> tuple[FloatArray, FloatArray]:
        move = self._approach
        if move is not None:
            u = (now_s - move.started_s) / move.duration_s
            s, rate = min_jerk(u)
            if u < 1.0:
                return move.starts + s * (move.goals - move.starts), (rate / move.duration_s) * (
                    move.goals - move.starts
                )
            self._approach = None
            self._show_started_s = move.started_s + move.duration_s
        return self.plan.offsets_at(self.plan.start_s + now_s - self._show_started_s)

    def _start_approach(self) -> None:
        """Plan the flight from the drones' positions to the first keyframe (its drone order
        becomes the show's: the plan's slots are permuted so drone i keeps slot i throughout)."""
        state = self._backend.state()
        pose = self._pose
        inverse = _turn(-pose.rotation_rad) / pose.scale
        starts = (state.positions_m - pose.center_m) @ inverse.T
        first = self.plan.slots_m[0]
        perm = assign_slots(starts, first)
        perm = perm[untangle(starts, first[perm], UNTANGLE_WITHIN_M)]
        self.plan = ShowPlan(
            self.plan.show, self.plan.slots_m[:, perm], self.plan.arrive_s, self.plan.leave_s
        )
        goals = self.plan.slots_m[0]
        longest_m = pose.scale * float(np.max(np.linalg.norm(goals - starts, axis=1), initial=0.0))
        swarm = self._cfg.swarm
        duration_s = max(
            MIN_JERK_PEAK_SPEED * longest_m / (TRANSITION_SPEED_SHARE * swarm.max_speed_mps),
            math.sqrt(
                MIN_JERK_PEAK_ACCEL * longest_m / (TRANSITION_SPEED_SHARE * swarm.max_accel_mps2)
            ),
            1e-3,
        )
        self._approach = _Approach(starts, goals.copy(), state.time_s, duration_s)

    def _follow_pose(self, dt_s: float) -> None:
        """Move the flown pose towards the requested one, at most as fast as POSE_SPEED_SHARE of
        the speed limit allows for the show's farthest drone."""
        radius_m = max(self.plan.extent_m()[0], 1e-6)
        now, wanted = self._pose, self._wanted
        shift = wanted.center_m - now.center_m
        turn = wanted.rotation_rad - now.rotation_rad
        grow = wanted.scale - now.scale
        speed_mps = (
            float(np.linalg.norm(shift)) + radius_m * abs(grow) + radius_m * now.scale * abs(turn)
        ) / dt_s
        budget_mps = POSE_SPEED_SHARE * self._cfg.swarm.max_speed_mps
        share = 1.0 if speed_mps <= budget_mps else budget_mps / speed_mps
        self._pose = ShowPose(
            now.center_m + share * shift, now.scale + share * grow, now.rotation_rad + share * turn
        )

    def _clamped(self, pose: ShowPose) -> ShowPose:
        """``pose`` with its scale in range and its centre where the whole show fits the goal
        box at any rotation (module docstring)."""
        lo_k, hi_k = self._scale_range
        scale = float(np.clip(pose.scale, lo_k, hi_k))
        radius_m, low, high = self.plan.extent_m()
        lo, hi = goal_bounds(self._cfg)
        reach = np.array([radius_m, radius_m, 0.0]) * scale
        c_lo = lo + reach - np.array([0.0, 0.0, low[2] * scale])
        c_hi = hi - reach - np.array([0.0, 0.0, high[2] * scale])
        centre = np.where(c_lo <= c_hi, np.clip(pose.center_m, c_lo, c_hi), 0.5 * (c_lo + c_hi))
        return ShowPose(centre, scale, pose.rotation_rad)


def _scale_range(plan: ShowPlan, cfg: Config) -> tuple[float, float]:
    """Smallest and largest show scale: spacing kept, speed and acceleration within limits."""
    swarm = cfg.swarm
    need_m = swarm.safety_distance_m + swarm.safety_margin_m
    gaps = [min_separation_m(slots) for slots in plan.slots_m]
    smallest = min(gaps) if plan.n_drones > 1 else math.inf
    low = need_m / smallest if math.isfinite(smallest) else 0.0
    peak_speed, peak_accel = 0.0, 0.0
    for k in range(1, len(plan.arrive_s)):
        move_m = float(np.max(np.linalg.norm(plan.slots_m[k] - plan.slots_m[k - 1], axis=1)))
        duration_s = float(plan.arrive_s[k] - plan.leave_s[k - 1])
        peak_speed = max(peak_speed, MIN_JERK_PEAK_SPEED * move_m / duration_s)
        peak_accel = max(peak_accel, MIN_JERK_PEAK_ACCEL * move_m / duration_s**2)
    high = min(
        TRANSITION_SPEED_SHARE * swarm.max_speed_mps / peak_speed if peak_speed else math.inf,
        TRANSITION_SPEED_SHARE * swarm.max_accel_mps2 / peak_accel if peak_accel else math.inf,
        4.0,
    )
    return low, max(low, high)


def _turn(angle_rad: float) -> FloatArray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
