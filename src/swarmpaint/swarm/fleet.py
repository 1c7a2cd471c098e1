"""The fleet API: one set of commands for a whole swarm, on any :class:`VehicleBackend` (paper III.A).

Take off, hover, follow a timed path as a formation, go to a formation, move it continuously by
hand, land and emergency-land. Each :meth:`Fleet.step` is one control tick: goals for the current
phase, the potential-field :class:`~swarmpaint.swarm.controller.SwarmController` (paper III.D)
turns them into safe setpoints, the backend flies them for ``dt_s``.

Phases and the commands each allows::

    LANDED          take_off
    TAKING_OFF      hover, land                          -> HOVERING when every drone is up
    HOVERING        hover, follow_path, go_to_formation, land
    FOLLOWING_PATH  hover, follow_path, go_to_formation, land   -> HOVERING at the path's end
    FORMATION       hover, follow_path, go_to_formation, set_formation_pose, land
    LANDING         (land again is a no-op)              -> LANDED when every drone is down
    EMERGENCY       nothing but emergency_land           -> LANDED when every drone is down

``emergency_land`` works in every phase. A normal landing lets each drone brake to a hover and
descend as soon as it is still, or after ``swarm.land_settle_s`` whether it is still or not (gusts
never keep a swarm in the air); both landings hold each drone's x, y (repulsion still acts) and
let a drone that has another airborne drone below it within ``r0`` wait, so no drone descends onto
another; a drone whose x, y is closer than the safety distance plus margin to a lower drone's (a
layered show) moves aside to a free touch-down point meanwhile (:func:`landing_spots_m`), so it
does not land on the other once that one is down. Motors stop on touchdown.

Safety rules that hold whatever the command or the configuration:

- every goal passes through one clamp, :func:`~swarmpaint.swarm.safety.goal_bounds`: the geofence
  inset by ``swarm.goal_margin_m`` plus the braking distance at the goal's speed, so no drone
  hovers on the fence or overshoots it at the end of a path;
- drones that start closer than ``swarm.safety_distance_m + swarm.safety_margin_m`` are refused
  at :meth:`Fleet.open`;
- take-off is one parallel climb: every drone rises at once (pairs stay level, so repulsion
  acts sideways only) while a layout closer than ``r0`` spreads about its centre to ``r0``;
- a path is flown by a compact formation when the requested one does not fit the zone;
- ``swarm.avoidance = "paper"`` (no safety filter) runs on a simulated backend only;
- with ``swarm.synchronized_transitions`` (default), a formation change whose starts and goals
  are at least ``sqrt(2) (safety_distance_m + safety_margin_m)`` apart flies synchronized
  straight lines (every drone leaves and arrives at once, at speeds proportional to its
  distance), which the least-squares assignment keeps that far apart by construction (CAPT,
  :mod:`swarmpaint.swarm.assignment`; above its exact limit the assignment is untangled and its
  paths are checked pair by pair); otherwise the log says why and the drones fly to fixed goals
  through the potential field. The safety filter acts in both cases.

A command is done when every drone is within GOAL_TOLERANCE_M of its goal and every commanded
velocity (the controller's smooth reference velocity, which gusts do not shake) is below
SETTLED_SPEED_MPS: with strong gusts the measured speeds of a hundred drones are never all low in
the same tick, and a take-off or a formation would never finish.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import StrEnum
from types import TracebackType

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, FlightError, InputDataError
from swarmpaint.swarm.assignment import (
    UNTANGLE_WITHIN_M,
    assign_slots,
    capt_separation_m,
    is_exact,
    synchronized_clearance_m,
    untangle,
)
from swarmpaint.swarm.controller import SwarmController
from swarmpaint.swarm.formations import Layout, Shape, as_layout, formation_slots
from swarmpaint.swarm.potentials import norms
from swarmpaint.swarm.safety import (
    MIN_FLIGHT_HEIGHT_M,
    SeparationMonitor,
    goal_bounds,
    layout_problems,
    min_separation_m,
)
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleBackend, VehicleState

log = logging.getLogger(__name__)

GOAL_TOLERANCE_M = 0.1
"""A goal counts as reached within this distance [m] ..."""
SETTLED_SPEED_MPS = 0.1
"""... and below this speed [m/s]."""
PAPER_FIELD_RISK = (
    "0.001 m between two drones when a 16-drone square formation turns by pi in simulation "
    "(0.40 m with the safety filter; safety distance 0.30 m)"
)
"""What the paper's plain potential field was measured to do without the safety filter."""
FLOOR_TARGET_M = -0.1
"""Descent setpoints end this far below the floor [m], so the thrust drops below the weight."""
LANDING_SLOWDOWN_PER_S = 2.0
"""Descent speed near the floor [m/s per m of height], never below MIN_DESCENT_MPS."""
MIN_DESCENT_MPS = 0.2
TRANSITION_SPEED_SHARE = 0.8
"""A synchronized transition's longest path peaks at this share of ``swarm.max_speed_mps`` and
``swarm.max_accel_mps2``, leaving the controller room to correct tracking errors."""
MIN_JERK_PEAK_SPEED = 1.875
"""Peak of ds/du of the minimum-jerk profile (at u = 1/2)."""
MIN_JERK_PEAK_ACCEL = 10.0 / math.sqrt(3.0)
"""Peak of |d2s/du2| of the minimum-jerk profile (at u = 1/2 -+ sqrt(3)/6)."""


class FleetPhase(StrEnum):
    """What the fleet is doing."""

    LANDED = "landed"
    TAKING_OFF = "taking_off"
    HOVERING = "hovering"
    FOLLOWING_PATH = "following_path"
    FORMATION = "formation"
    LANDING = "landing"
    EMERGENCY = "emergency"


@dataclass(frozen=True)
class FleetState:
    """The fleet after one control tick; arrays are ``(n, 3)`` [m, m/s; world frame] or ``(n,)``."""

    time_s: float
    phase: FleetPhase
    positions_m: FloatArray
    velocities_mps: FloatArray
    goals_m: FloatArray
    """Where each drone is commanded to be now (its slot on the path, in the formation, ...); during
    a synchronized formation change its slot in the new formation, not its point on the line."""
    airborne: BoolArray
    min_separation_m: float
    """Smallest distance between two drones [m]; ``inf`` for one drone."""
    path: TimedPath | None
    """The centre path being followed (FOLLOWING_PATH only)."""
    path_progress: float
    """0..1 along ``path``; 0 while approaching its start."""
    approaching: bool = False
    """FOLLOWING_PATH: True while flying to the path's start, before the path clock runs."""
    withdrawn: BoolArray | None = None
    """``(n,)`` drones out of the fleet's control (lost link, low battery); None when none is."""

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return int(self.positions_m.shape[0])


@dataclass(frozen=True)
class _Transition:
    """A synchronized straight-line formation change: every drone at ``start + s(t) (goal -
    start)``, with the minimum-jerk profile ``s = 10 u^3 - 15 u^4 + 6 u^5``, ``u = t /
    duration_s``: zero speed and acceleration at both ends, so drones arrive without overshoot."""

    starts_m: FloatArray
    goals_m: FloatArray
    started_s: float
    duration_s: float

    @classmethod
    def plan(
        cls,
        starts_m: FloatArray,
        goals_m: FloatArray,
        now_s: float,
        speed_mps: float,
        accel_mps2: float,
    ) -> _Transition:
        """The shortest duration whose longest path keeps within ``speed_mps`` and ``accel_mps2``
        (the profile peaks at 1.875 L / T and 5.774 L / T^2)."""
        longest_m = float(np.max(norms(goals_m - starts_m), initial=0.0))
        duration_s = max(
            MIN_JERK_PEAK_SPEED * longest_m / speed_mps,
            math.sqrt(MIN_JERK_PEAK_ACCEL * longest_m / accel_mps2),
        )
        return cls(starts_m.copy(), goals_m.copy(), now_s, duration_s)

    def progress(self, t_s: float) -> tuple[float, float]:
        """``s`` and ``ds/dt`` [1/s] at fleet time ``t_s``."""
        u = min(max((t_s - self.started_s) / self.duration_s, 0.0), 1.0)
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        rate_per_s = 30.0 * u**2 * (1.0 - u) ** 2 / self.duration_s
        return s, rate_per_s


@dataclass
class _PathPlan:
    path: TimedPath
    offsets_m: FloatArray
    started_s: float | None = None


class Fleet:
    """Commands for every drone of ``backend``; ``with Fleet(...) as fleet:`` lands all on exit."""

    def __init__(self, backend: VehicleBackend, cfg: Config) -> None:
        self._backend = backend
        self._cfg = cfg
        self._is_open = False

    def open(self) -> None:
        """Open the backend and start LANDED, holding every drone where it is.

        Raises ConfigError (and closes the backend again) for ``avoidance = "paper"`` on a backend
        that is not a simulation, or for drones that start closer than the safety distance.
        """
        _check_avoidance(self._cfg, self._backend)
        self._backend.open()
        try:
            state = self._backend.state()
            _check_start_layout(state.positions_m, self._cfg)
        except BaseException:
            self._backend.close()
            raise
        self._controller = SwarmController(self._cfg.swarm, self._cfg.zone)
        self._controller.reset(state.positions_m)
        self._separation = SeparationMonitor(2.0 * self._cfg.swarm.r0_m)
        n = state.n_drones
        self._phase = FleetPhase.LANDED
        self._goals = state.positions_m.copy()
        self._goal_vel = np.zeros((n, 3))
        self._active = np.zeros(n, dtype=bool)
        self._command_vel = np.zeros((n, 3))
        self._shape: Layout | None = None
        self._perm = np.arange(n)
        self._spacing_m = self._cfg.swarm.spacing_m
        self._plan: _PathPlan | None = None
        self._transition: _Transition | None = None
        self._descent_z = np.zeros(n)
        self._descent_vz = np.zeros(n)
        self._settling = np.zeros(n, dtype=bool)
        self._settle_until_s = 0.0
        self._withdrawn = np.zeros(n, dtype=bool)
        self._is_open = True
        self._last = self._make_state(state)

    def close(self) -> None:
        """Land every drone (emergency landing if a normal one fails), then close the backend."""
        if not self._is_open:
            return
        try:
            self._land_all()
        finally:
            self._is_open = False
            self._backend.close()

    def __enter__(self) -> Fleet:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is not None and self._is_open:
            log.warning("leaving the fleet block on %s: landing every drone", type(exc).__name__)
        self.close()

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return self._backend.n_drones

    @property
    def phase(self) -> FleetPhase:
        """The current phase."""
        return self._phase

    @property
    def state(self) -> FleetState:
        """The fleet as of the last tick (or of :meth:`open`)."""
        self._check_open()
        return self._last

    @property
    def is_idle(self) -> bool:
        """True when the current command is done: landed, or hovering / formation reached."""
        self._check_open()
        if self._phase is FleetPhase.LANDED:
            return True
        if self._phase is FleetPhase.FORMATION and self._transition is not None:
            return False
        if self._phase in (FleetPhase.HOVERING, FleetPhase.FORMATION):
            return self._reached(self._last.positions_m)
        return False

    def take_off(self, height_m: float | None = None) -> None:
        """Every drone up to ``height_m`` (default ``swarm.takeoff_height_m``), all at once.

        Drones that start closer than ``r0`` climb to their layout spread about its centre until
        neighbours are ``r0`` apart (closer, the repulsion keeps a swarm from ever settling);
        FlightError when that layout does not fit inside the goal box.
        """
        self._require("take off", FleetPhase.LANDED)
        self._preflight()
        height = self._cfg.swarm.takeoff_height_m if height_m is None else float(height_m)
        ceiling_m = goal_bounds(self._cfg)[1][2]
        if not (MIN_FLIGHT_HEIGHT_M <= height <= ceiling_m):
            raise FlightError(
                f"take-off height {height} m is outside [{MIN_FLIGHT_HEIGHT_M}, {ceiling_m:.2f}] m "
                "(minimum flight height to the geofence ceiling less swarm.goal_margin_m); "
                "choose a height in that range"
            )
        state = self._backend.state()
        offsets = _spread_layout(state.positions_m, self._cfg.swarm.r0_m)
        centre = np.append(state.positions_m[:, :2].mean(axis=0), height)
        what = f"the take-off layout of {self.n_drones} drones spread to swarm.r0_m"
        self._set_goals(self._fit_centre(centre[None, :], offsets, what)[0] + offsets)
        self._active[:] = True
        self._controller.reset(state.positions_m)
        self._set_phase(FleetPhase.TAKING_OFF)

    def hover(self) -> None:
        """Hold every drone where it is now (stops a path or a formation move)."""
        self._require(
            "hover",
            FleetPhase.TAKING_OFF,
            FleetPhase.HOVERING,
            FleetPhase.FOLLOWING_PATH,
            FleetPhase.FORMATION,
        )
        self._active[:] = True
        self._hold_here()
        self._set_phase(FleetPhase.HOVERING)

    def land(self) -> None:
        """Each drone brakes to a hover, then descends at ``vehicle.landing_speed_mps``.

        A drone descends as soon as it is slower than SETTLED_SPEED_MPS, and every drone after
        ``swarm.land_settle_s`` at the latest; motors stop on touchdown.
        """
        if self._phase in (FleetPhase.LANDED, FleetPhase.LANDING):
            return
        self._require(
            "land",
            FleetPhase.TAKING_OFF,
            FleetPhase.HOVERING,
            FleetPhase.FOLLOWING_PATH,
            FleetPhase.FORMATION,
        )
        self._hold_here(clamp_height=False)
        self._aim_at_landing_spots()
        self._settling = self._active.copy()
        self._settle_until_s = self._backend.state().time_s + self._cfg.swarm.land_settle_s
        self._set_phase(FleetPhase.LANDING)

    def emergency_land(self) -> None:
        """Descend every airborne drone now at ``vehicle.emergency_speed_mps``; works in every phase."""
        self._check_open()
        if self._phase in (FleetPhase.LANDED, FleetPhase.EMERGENCY):
            return
        self._hold_here(clamp_height=False)
        self._aim_at_landing_spots()
        self._settling[:] = False
        self._set_phase(FleetPhase.EMERGENCY)

    def go_to_formation(
        self,
        shape: Layout | str,
        center_m: npt.ArrayLike,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
    ) -> None:
        """Fly into ``shape`` around ``center_m``; drones get slots by least total squared travel,
        and fly there on synchronized straight lines where that is provably clear (module docstring)."""
        self._require(
            "go to a formation",
            FleetPhase.HOVERING,
            FleetPhase.FOLLOWING_PATH,
            FleetPhase.FORMATION,
        )
        self._shape = as_layout(shape)
        slots = self._fitted_slots(center_m, spacing_m, rotation_rad)
        state = self._backend.state()
        self._perm = assign_slots(state.positions_m, slots)
        if not is_exact(self.n_drones):  # the blocks leave pairs that may meet: swap them apart
            self._perm = self._perm[
                untangle(state.positions_m, slots[self._perm], UNTANGLE_WITHIN_M)
            ]
        goals = slots[self._perm]
        self._set_goals(goals)
        self._transition = self._synchronized_transition(state, goals)
        self._set_phase(FleetPhase.FORMATION)

    def set_formation_pose(
        self,
        center_m: npt.ArrayLike,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
        shape: Layout | str | None = None,
    ) -> None:
        """Move, spread and turn the current formation (hand control); re-assigns only on a new shape."""
        self._require("set the formation pose", FleetPhase.FORMATION)
        if shape is not None and as_layout(shape) is not self._shape:
            self.go_to_formation(shape, center_m, spacing_m, rotation_rad)
            return
        slots = self._fitted_slots(center_m, spacing_m, rotation_rad)
        self._set_goals(slots[self._perm])

    def follow_path(
        self,
        path: TimedPath,
        shape: Shape | str | None = Shape.LINE,
        spacing_m: float | None = None,
        rotation_rad: float = 0.0,
    ) -> None:
        """The formation's centre flies ``path`` on its timing, after first flying to its start.

        ``shape=None`` keeps the drones' current arrangement around their centroid. When the
        requested formation does not fit the zone, a compact one flies the path instead
        (:meth:`_path_slots`). The centre is kept inside the goal box at the path's top speed
        shrunk by the formation's extent, so every drone has room to brake before the fence.
        """
        self._require(
            "follow a path", FleetPhase.HOVERING, FleetPhase.FOLLOWING_PATH, FleetPhase.FORMATION
        )
        speed_mps = _top_speed_mps(path)
        if shape is None:
            offsets = self._goals - self._goals.mean(axis=0)
            offsets[:, 2] = 0.0
        else:
            slots = self._path_slots(Shape(shape), spacing_m, rotation_rad, speed_mps)
            start = slots + path.points_m[0]
            offsets = slots[assign_slots(self._backend.state().positions_m, start)]
        kind = "the current" if shape is None else f"a {self._shape}"
        what = f"{kind} formation of {self.n_drones} drones on a path at {speed_mps:.2f} m/s"
        centre = self._fit_centre(path.points_m, offsets, what, speed_mps)
        self._plan = _PathPlan(TimedPath(path.t_s.copy(), centre), offsets)
        self._set_goals(centre[0] + offsets)
        self._set_phase(FleetPhase.FOLLOWING_PATH)

    def step(self, dt_s: float) -> FleetState:
        """One control tick of ``dt_s`` seconds: goals, controller, backend; returns the new state."""
        self._check_open()
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise FlightError(f"step needs a positive time step dt_s, got {dt_s}")
        state = self._backend.state()
        self._active &= ~self._withdrawn
        self._update_goals(state, dt_s)
        positions, velocities = self._setpoints(state, dt_s)
        self._backend.send_setpoints(positions, velocities, self._active.copy())
        self._backend.advance(dt_s)
        after = self._backend.state()
        self._handle_faults(after)
        self._update_phase(after)
        self._last = self._make_state(after)
        return self._last

    def run_until_idle(self, dt_s: float, timeout_s: float) -> FleetState:
        """Step until :attr:`is_idle`; FlightError after ``timeout_s`` of fleet time."""
        steps = math.ceil(timeout_s / dt_s)
        for _ in range(steps):
            if self.is_idle:
                return self._last
            self.step(dt_s)
        if self.is_idle:
            return self._last
        raise FlightError(
            f"the fleet did not finish {self._phase.value} within {timeout_s} s; "
            "check the goals are reachable inside the geofence"
        )

    def _preflight(self) -> None:
        """FlightError listing every problem of the backend's pre-flight check and of the
        drones' layout (outside the geofence, too close), one per line; nothing when all is well."""
        state = self._backend.state()
        problems = [*self._backend.problems(), *layout_problems(state.positions_m, self._cfg)]
        if problems:
            lines = "\n".join(f"  - {p}" for p in problems)
            raise FlightError(f"take-off refused, the pre-flight check failed:\n{lines}")

    def _handle_faults(self, state: VehicleState) -> None:
        """Drones the backend withdrew stay where they are as obstacles, and the others carry
        on, hover or land (``swarm.on_drone_lost``); a backend's land request lands every drone."""
        flying = (
            FleetPhase.TAKING_OFF,
            FleetPhase.HOVERING,
            FleetPhase.FOLLOWING_PATH,
            FleetPhase.FORMATION,
        )
        if state.withdrawn is not None and np.any(state.withdrawn & ~self._withdrawn):
            new = state.withdrawn & ~self._withdrawn
            self._withdrawn |= new
            self._active &= ~new
            self._goals[new] = state.positions_m[new]
            policy = self._cfg.swarm.on_drone_lost
            log.warning(
                "fleet: drone(s) %s out of control, kept clear of as obstacles; the others %s",
                ", ".join(str(i) for i in np.flatnonzero(new)),
                {"continue": "carry on", "hover": "hover", "land": "land"}[policy],
            )
            if self._withdrawn.all() and self._phase in flying:
                log.error("fleet: every drone is out of control; nothing left to fly")
                self.land()
            elif self._phase in flying and policy == "hover":
                self.hover()
                self._active &= ~self._withdrawn
            elif self._phase in flying and policy == "land":
                self.land()
        if state.land_reason is not None and self._phase in flying:
            log.warning("fleet: landing every drone: %s", state.land_reason)
            self.land()

    def _update_goals(self, state: VehicleState, dt_s: float) -> None:
        if self._phase is FleetPhase.FOLLOWING_PATH and self._plan is not None:
            self._update_path_goals(state, dt_s)
        elif self._phase is FleetPhase.FORMATION and self._transition is not None:
            self._update_transition_goals(state, dt_s)

    def _synchronized_transition(
        self, state: VehicleState, goals_m: FloatArray
    ) -> _Transition | None:
        """The synchronized straight-line move to ``goals_m``, or None (logged) where it is off
        or not provably clear: CAPT's separations are checked, and for an assignment that is
        not exact the paths themselves (:func:`synchronized_clearance_m`)."""
        swarm = self._cfg.swarm
        starts = state.positions_m
        moves = goals_m - starts
        longest_m = float(np.max(norms(moves), initial=0.0))
        if not swarm.synchronized_transitions or longest_m < GOAL_TOLERANCE_M:
            return None
        distance_m = swarm.safety_distance_m + swarm.safety_margin_m
        need_m = capt_separation_m(distance_m)
        gaps_m = (min_separation_m(starts), min_separation_m(goals_m))
        why = ""
        if swarm.avoidance == "paper":
            why = "swarm.avoidance = 'paper' flies the paper's potential field alone"
        elif self._withdrawn.any():
            why = "drones out of control stay where they are"
        elif min(gaps_m) < need_m:
            why = (
                f"starts {gaps_m[0]:.3f} m and goals {gaps_m[1]:.3f} m apart, CAPT needs "
                f"{need_m:.3f} m (sqrt(2) x safety distance + margin)"
            )
        elif not is_exact(self.n_drones):
            clearance_m = synchronized_clearance_m(starts, goals_m, distance_m)
            if clearance_m < distance_m:
                why = f"two straight paths come {clearance_m:.3f} m close"
        if why:
            log.info("formation change on fixed goals, not synchronized straight lines: %s", why)
            return None
        return _Transition.plan(
            starts,
            goals_m,
            state.time_s,
            TRANSITION_SPEED_SHARE * swarm.max_speed_mps,
            TRANSITION_SPEED_SHARE * swarm.max_accel_mps2,
        )

    def _update_transition_goals(self, state: VehicleState, dt_s: float) -> None:
        """Goals and goal velocities on the synchronized straight lines at the end of this tick;
        the final goals once every drone has arrived."""
        move = self._transition
        assert move is not None
        s, rate_per_s = move.progress(state.time_s + dt_s)
        flying = ~self._withdrawn
        moves = move.goals_m - move.starts_m
        self._goals[flying] = move.starts_m[flying] + s * moves[flying]
        self._goal_vel[flying] = rate_per_s * moves[flying]
        if state.time_s + dt_s >= move.started_s + move.duration_s:
            self._goals[flying] = move.goals_m[flying]
            self._goal_vel[:] = 0.0
            self._transition = None

    def _update_path_goals(self, state: VehicleState, dt_s: float) -> None:
        plan = self._plan
        assert plan is not None
        if plan.started_s is None:
            if not self._reached(self._last.positions_m):
                return
            plan.started_s = state.time_s
        tau_s = plan.path.t_s[0] + state.time_s + dt_s - plan.started_s
        centre = plan.path.position_at(tau_s)
        ahead = plan.path.position_at(tau_s + dt_s)
        self._goals = centre + plan.offsets_m
        self._goal_vel = np.broadcast_to((ahead - centre) / dt_s, self._goals.shape).copy()

    def _setpoints(self, state: VehicleState, dt_s: float) -> tuple[FloatArray, FloatArray]:
        if self._phase is FleetPhase.LANDED:
            self._command_vel = np.zeros_like(state.positions_m)
            return state.positions_m, self._command_vel.copy()
        descending = self._descending()
        if descending is not None:
            self._lower_descent(state, dt_s, descending)
            self._goals[descending, 2] = np.maximum(self._descent_z[descending], 0.0)
        sp = self._controller.step(
            state.positions_m,
            state.velocities_mps,
            self._goals,
            dt_s,
            goal_velocities_mps=self._goal_vel,
            active=self._active,
        )
        positions, velocities = sp.positions_m, sp.velocities_mps
        self._command_vel = sp.velocities_mps.copy()
        if descending is not None:
            positions[descending, 2] = self._descent_z[descending]
            velocities[descending, 2] = self._descent_vz[descending]
        return positions, velocities

    def _descending(self) -> BoolArray | None:
        """``(n,)`` the drones whose height follows a descent now, or None when none does."""
        if self._phase is FleetPhase.EMERGENCY:
            return np.ones(self.n_drones, dtype=bool)
        if self._phase is FleetPhase.LANDING:
            return ~self._settling
        return None

    def _lower_descent(self, state: VehicleState, dt_s: float, descending: BoolArray) -> None:
        """Move each descending drone's height setpoint down; a drone above another waits."""
        vcfg = self._cfg.vehicle
        top = (
            vcfg.emergency_speed_mps
            if self._phase is FleetPhase.EMERGENCY
            else vcfg.landing_speed_mps
        )
        speed = np.clip(LANDING_SLOWDOWN_PER_S * self._descent_z, MIN_DESCENT_MPS, top)
        waiting = _waiting_above(
            state.positions_m, state.airborne & self._active, self._cfg.swarm.r0_m
        )
        speed[waiting | ~self._active | ~descending] = 0.0
        self._descent_z = np.maximum(self._descent_z - speed * dt_s, FLOOR_TARGET_M)
        self._descent_vz = np.where(self._descent_z > FLOOR_TARGET_M, -speed, 0.0)

    def _update_phase(self, state: VehicleState) -> None:
        phase = self._phase
        if phase is FleetPhase.TAKING_OFF and self._reached(state.positions_m):
            self._set_phase(FleetPhase.HOVERING)
        elif phase in (FleetPhase.LANDING, FleetPhase.EMERGENCY):
            if self._settling.any():
                self._start_descents(state)
            down = ~state.airborne & (self._descent_z <= 0.0)
            self._active &= ~down
            if not self._active.any():
                self._plan = None
                self._set_phase(FleetPhase.LANDED)
        elif phase is FleetPhase.FOLLOWING_PATH and self._plan is not None:
            plan = self._plan
            if plan.started_s is not None and state.time_s - plan.started_s >= plan.path.duration_s:
                self._plan = None
                self._goal_vel[:] = 0.0
                self._set_phase(FleetPhase.HOVERING)

    def _start_descents(self, state: VehicleState) -> None:
        """Landing: each drone still braking starts down once slow, or when the settle time is up."""
        slow = norms(state.velocities_mps) < SETTLED_SPEED_MPS
        go = self._settling & (slow | (state.time_s >= self._settle_until_s))
        if not go.any():
            return
        lo, hi = goal_bounds(self._cfg)
        lo[2] = 0.0
        self._goals[go, 2] = np.clip(state.positions_m[go, 2], lo[2], hi[2])
        self._descent_z[go] = state.positions_m[go, 2]
        self._settling &= ~go

    def _aim_at_landing_spots(self) -> None:
        """Goals over touch-down points at least the safety distance plus margin apart: a drone
        above another (a layered show) moves aside as it waits, instead of landing on it."""
        state = self._backend.state()
        lo, hi = goal_bounds(self._cfg)
        height_m = np.where(state.airborne & self._active, state.positions_m[:, 2], -np.inf)
        apart_m = self._cfg.swarm.safety_distance_m + self._cfg.swarm.safety_margin_m
        spots = landing_spots_m(self._goals[:, :2], height_m, apart_m, lo[:2], hi[:2])
        self._goals[:, :2] = spots

    def _hold_here(self, clamp_height: bool = True) -> None:
        """Goals on the drones' positions, clamped into the goal box (its floor at the ground when
        ``clamp_height`` is False, for landing)."""
        state = self._backend.state()
        lo, hi = goal_bounds(self._cfg)
        if not clamp_height:
            lo[2] = 0.0
        self._set_goals(np.clip(state.positions_m, lo, hi))
        self._descent_z = state.positions_m[:, 2].copy()
        self._descent_vz = np.zeros(state.n_drones)
        self._plan = None

    def _steer(self, goals_m: FloatArray, velocities_mps: FloatArray) -> None:
        """Goals ``(n, 3)`` and their velocities for the formation phase, set each tick by a
        subclass that moves the formation itself (a show): drones out of control keep theirs
        (obstacles where they were lost), and a synchronized transition under way ends."""
        flying = ~self._withdrawn
        self._goals[flying] = goals_m[flying]
        self._goal_vel[flying] = velocities_mps[flying]
        self._goal_vel[~flying] = 0.0
        self._transition = None

    def _set_goals(self, goals_m: FloatArray) -> None:
        """New fixed goals ``(n, 3)`` (goal velocities zero); ends a synchronized transition."""
        self._goals = goals_m
        self._goal_vel = np.zeros_like(goals_m)
        self._transition = None

    def _spacing(self, spacing_m: float | None) -> float:
        spacing = self._spacing_m if spacing_m is None else float(spacing_m)
        smallest = self._cfg.swarm.safety_distance_m + self._cfg.swarm.safety_margin_m
        if not math.isfinite(spacing):
            raise FlightError(f"formation spacing must be a finite number of metres, got {spacing}")
        if spacing < smallest:
            log.debug("spacing %.3f m raised to the safe minimum %.3f m", spacing, smallest)
        self._spacing_m = max(spacing, smallest)
        return self._spacing_m

    def _fitted_slots(
        self, center_m: npt.ArrayLike, spacing_m: float | None, rotation_rad: float
    ) -> FloatArray:
        """Slots of the current shape, the centre moved (if needed) so every slot is inside."""
        assert self._shape is not None
        centre = np.asarray(center_m, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(centre)):  # the slots are made at 0: check the centre here
            raise InputDataError(f"formation centre must be 3 finite numbers [m], got {center_m!r}")
        slots = formation_slots(
            self._shape, self.n_drones, np.zeros(3), self._spacing(spacing_m), rotation_rad
        )
        what = f"a {self._shape} formation of {self.n_drones} drones"
        fitted: FloatArray = self._fit_centre(centre[None, :], slots, what)[0] + slots
        return fitted

    def _path_slots(
        self, shape: Shape, spacing_m: float | None, rotation_rad: float, speed_mps: float
    ) -> FloatArray:
        """Slot offsets ``(n, 3)`` of the formation that flies a path at ``speed_mps``.

        The requested shape and spacing when they fit the goal box; otherwise the first that fits
        of the same shape, a grid and a circle, all at the compact spacing ``max(r0, safety
        distance + margin)`` (the closest spacing at which the repulsion is at rest, so the
        formation can settle at the path's start); the requested one when none fits (the caller
        then refuses the path, naming it). Sets the formation's shape.
        """
        swarm = self._cfg.swarm
        compact_m = max(swarm.r0_m, swarm.safety_distance_m + swarm.safety_margin_m)
        wanted = (shape, self._spacing(spacing_m))
        options = [wanted, (shape, compact_m), (Shape.GRID, compact_m), (Shape.CIRCLE, compact_m)]
        lo, hi = goal_bounds(self._cfg, speed_mps)
        for kind, spacing in options:
            slots = formation_slots(kind, self.n_drones, np.zeros(3), spacing, rotation_rad)
            if np.all(np.ptp(slots, axis=0)[:2] <= (hi - lo)[:2] + 1e-9):
                break
        else:
            kind, spacing = wanted
            slots = formation_slots(kind, self.n_drones, np.zeros(3), spacing, rotation_rad)
        if (kind, spacing) != wanted:
            log.info(
                "a %s of %d drones at %.2f m does not fit the zone: the path is flown by a %s "
                "at %.2f m",
                shape.value,
                self.n_drones,
                wanted[1],
                kind.value,
                spacing,
            )
        self._shape = kind
        return slots

    def _fit_centre(
        self, centres_m: FloatArray, offsets_m: FloatArray, what: str, speed_mps: float = 0.0
    ) -> FloatArray:
        """Centres ``(k, 3)`` clamped so that centre + every offset stays inside the goal box."""
        lo, hi = goal_bounds(self._cfg, speed_mps)
        lo_c, hi_c = lo - offsets_m.min(axis=0), hi - offsets_m.max(axis=0)
        if np.any(lo_c > hi_c + 1e-9):
            raise FlightError(
                f"{what} spans {_box_text(np.ptp(offsets_m, axis=0))}, more than the "
                f"{_box_text(hi - lo)} the geofence leaves for goals: "
                "use a smaller spacing, fewer drones or a larger zone"
            )
        return np.clip(centres_m, lo_c, np.maximum(lo_c, hi_c))

    def _reached(self, positions_m: FloatArray) -> bool:
        """Every drone near its goal, every commanded velocity settled (module docstring);
        withdrawn drones do not count."""
        mine = ~self._withdrawn
        error = norms(positions_m[mine] - self._goals[mine])
        speed = norms(self._command_vel[mine])
        return bool(np.all(error < GOAL_TOLERANCE_M) and np.all(speed < SETTLED_SPEED_MPS))

    def _land_all(self) -> None:
        """Bring every drone down before closing; emergency landing if the normal one fails."""
        dt_s = 1.0 / self._cfg.swarm.control_rate_hz
        if self._phase is FleetPhase.LANDED:
            return
        try:
            if self._phase is not FleetPhase.EMERGENCY:
                self.land()
            self._run_to_landed(dt_s)
        except FlightError:
            log.exception("normal landing failed; emergency landing")
            self.emergency_land()
            self._run_to_landed(dt_s)

    def _run_to_landed(self, dt_s: float) -> None:
        height = float(np.max(self._backend.state().positions_m[:, 2], initial=0.0))
        timeout_s = 30.0 + 4.0 * height / MIN_DESCENT_MPS
        for _ in range(math.ceil(timeout_s / dt_s)):
            if self._phase is FleetPhase.LANDED:
                return
            self.step(dt_s)
        raise FlightError(f"drones still airborne {timeout_s:.0f} s after the landing command")

    def _require(self, action: str, *allowed: FleetPhase) -> None:
        self._check_open()
        if self._phase not in allowed:
            names = ", ".join(p.value for p in allowed)
            hint = " (emergency landing in progress)" if self._phase is FleetPhase.EMERGENCY else ""
            raise FlightError(
                f"cannot {action} while {self._phase.value}{hint}; allowed when: {names}"
            )

    def _set_phase(self, phase: FleetPhase) -> None:
        if phase is not self._phase:
            log.info("fleet: %s -> %s", self._phase.value, phase.value)
        self._phase = phase

    def _make_state(self, state: VehicleState) -> FleetState:
        plan = self._plan
        progress = 0.0
        if plan is not None and plan.started_s is not None and plan.path.duration_s > 0:
            progress = min(1.0, (state.time_s - plan.started_s) / plan.path.duration_s)
        return FleetState(
            time_s=state.time_s,
            phase=self._phase,
            positions_m=state.positions_m,
            velocities_mps=state.velocities_mps,
            goals_m=(self._goals if self._transition is None else self._transition.goals_m).copy(),
            airborne=state.airborne,
            min_separation_m=self._separation(state.positions_m),
            path=plan.path if plan is not None else None,
            path_progress=progress,
            approaching=plan is not None and plan.started_s is None,
            withdrawn=self._withdrawn.copy() if self._withdrawn.any() else None,
        )

    def _check_open(self) -> None:
        if not self._is_open:
            raise FlightError("the fleet is not open: call open() or use it in a with block")


def _check_avoidance(cfg: Config, backend: VehicleBackend) -> None:
    """Refuse the paper's plain field (no safety filter) off simulation; warn loudly in it."""
    if cfg.swarm.avoidance != "paper":
        return
    if not backend.is_simulated:
        raise ConfigError(
            f"swarm.avoidance = 'paper' is refused on {type(backend).__name__}: the plain "
            f"potential field came {PAPER_FIELD_RISK}; it runs on the simulator only, "
            "use swarm.avoidance = 'safe' for real drones"
        )
    log.warning(
        "swarm.avoidance = 'paper': no safety filter, drones may collide; measured %s",
        PAPER_FIELD_RISK,
    )


def _check_start_layout(positions_m: FloatArray, cfg: Config) -> None:
    """ConfigError when two drones start closer than the safety distance plus its margin.

    The safety filter keeps ``swarm.safety_distance_m + swarm.safety_margin_m`` between the
    references and the margin absorbs the drones' tracking error; drones that start inside the
    margin could be pushed below the safety distance by the first gust.
    """
    gap_m = min_separation_m(positions_m)
    swarm = cfg.swarm
    least_m = swarm.safety_distance_m + swarm.safety_margin_m
    if gap_m < least_m - 1e-9:
        raise ConfigError(
            f"drones start {gap_m:.3f} m apart, closer than swarm.safety_distance_m = "
            f"{swarm.safety_distance_m} m + swarm.safety_margin_m = {swarm.safety_margin_m} m: "
            f"place them at least {least_m:.2f} m apart (the simulator's floor grid: "
            "vehicle.floor_spacing_m; enlarge the zone or use fewer drones to make room)"
        )


def _spread_layout(positions_m: FloatArray, spacing_m: float) -> FloatArray:
    """Horizontal offsets ``(n, 3)`` of the drones from their centre, spread to ``spacing_m``.

    The layout is scaled about its centre by ``spacing_m / nearest horizontal gap`` when that
    gap is smaller (never shrunk); z offsets are 0.
    """
    offsets: FloatArray = positions_m - positions_m.mean(axis=0)
    offsets[:, 2] = 0.0
    gap_m = min_separation_m(offsets)
    if 1e-9 < gap_m < spacing_m:
        offsets *= spacing_m / gap_m
    return offsets


def _top_speed_mps(path: TimedPath) -> float:
    """Fastest speed along ``path`` [m/s]: its longest step per time step (0 for one point)."""
    if path.t_s.size < 2:
        return 0.0
    return float(np.max(norms(np.diff(path.points_m, axis=0)) / np.diff(path.t_s)))


def _waiting_above(positions_m: FloatArray, flying: BoolArray, r0_m: float) -> BoolArray:
    """``(n,)`` True for a drone with a lower flying drone within r0 horizontally."""
    waiting = np.zeros(positions_m.shape[0], dtype=bool)
    if positions_m.shape[0] < 2:
        return waiting
    pairs = cKDTree(positions_m[:, :2]).query_pairs(r0_m, output_type="ndarray")
    if pairs.size == 0:
        return waiting
    i, j = pairs[:, 0], pairs[:, 1]
    i_higher = positions_m[i, 2] > positions_m[j, 2]
    upper = np.where(i_higher, i, j)
    lower = np.where(i_higher, j, i)
    waiting[upper[flying[lower]]] = True
    return waiting


LANDING_RINGS = 40
"""Rings of candidate points :func:`landing_spots_m` tries around a drone's own spot."""


def landing_spots_m(
    xy_m: FloatArray, height_m: FloatArray, apart_m: float, lo_m: FloatArray, hi_m: FloatArray
) -> FloatArray:
    """Touch-down points ``(n, 2)`` [m] at least ``apart_m`` apart: each drone's own ``xy_m``,
    except for the higher drone of two closer than that (``height_m`` -inf: fixed, as drones
    already down or out of control), which takes the nearest free point, inside ``lo_m`` ..
    ``hi_m``, on rings ``apart_m`` apart around its own (it keeps its own where none is free)."""
    spots = xy_m.copy()
    if len(spots) < 2:
        return spots
    pairs = cKDTree(spots).query_pairs(apart_m * (1 - 1e-9), output_type="ndarray")
    if pairs.size == 0:
        return spots
    i, j = pairs[:, 0], pairs[:, 1]
    movers = np.unique(np.where(height_m[i] >= height_m[j], i, j))
    movers = movers[np.isfinite(height_m[movers])]
    cells: dict[tuple[int, int], list[int]] = {}

    def cell(p: FloatArray) -> tuple[int, int]:
        return math.floor(p[0] / apart_m), math.floor(p[1] / apart_m)

    def free(p: FloatArray) -> bool:
        cx, cy = cell(p)
        return all(
            np.hypot(*(spots[k] - p)) >= apart_m
            for dx in (-1, 0, 1)
            for dy in (-1, 0, 1)
            for k in cells.get((cx + dx, cy + dy), ())
        )

    for k in np.setdiff1d(np.arange(len(spots)), movers):
        cells.setdefault(cell(spots[k]), []).append(int(k))
    for k in movers[np.argsort(height_m[movers], kind="stable")]:  # the lower ones first
        own = spots[k].copy()
        for ring in range(LANDING_RINGS + 1):
            count = max(1, 6 * ring)
            turns = 2 * math.pi * np.arange(count) / count
            around = own + ring * apart_m * np.column_stack([np.cos(turns), np.sin(turns)])
            inside = around[np.all((around >= lo_m) & (around <= hi_m), axis=1)]
            spot = next((p for p in inside if free(p)), None)
            if spot is not None:
                spots[k] = spot
                break
        cells.setdefault(cell(spots[k]), []).append(int(k))
    return spots


def _box_text(extent_m: FloatArray) -> str:
    """``x x y x z`` sizes [m] for a message, e.g. ``1.44 m x 0.00 m x 1.94 m (x, y, z)``."""
    return " x ".join(f"{v:.2f} m" for v in extent_m) + " (x, y, z)"
