"""Potential-field swarm controller with a safety filter (paper III.D, plus what it lacks).

One control tick, vectorized over drones (structure of arrays, no per-drone Python loop):

1. **Reference points.** The controller keeps one reference point per drone, started at
   :meth:`SwarmController.reset` (or at the first step) on the drones' positions and integrated as
   ``ref += v dt``; the setpoint sent to a drone is ``(ref, v)``. Interactions are computed between
   reference points, a smooth state the controller owns, so its guarantees hold exactly for the
   references; a drone that falls behind drags its reference with it (the reference never leads its
   drone by more than ``leash_m``) and an inactive drone's reference sits on the drone.
2. **Potential field** (:mod:`swarmpaint.swarm.potentials`), used as a velocity command:
   ``v = v_goal + k_a (q_g - q) + sum (k_r / r0)(1 - d/r0) u`` over neighbours closer than ``r0``
   (drones, and obstacle points), found with a k-d tree. ``v_goal`` is the goal's own velocity
   (feed-forward when the goal moves along a timed path).
3. **Right-hand rule** (``avoidance = "safe"``): a pair whose goal-seeking velocities close on each
   other (faster than PASS_DEADBAND_MPS) sidesteps to its right, up to ``pass_speed_mps`` along
   ``u x z`` (each drone to its own right),
   fading out between ``r0`` and ``2 r0``; a drone heading for an obstacle point sidesteps the
   same way. This breaks the symmetry of exact head-on swaps, where a pure potential field stalls
   face to face (a local minimum of the total potential).
4. **Limits**: the change of velocity per tick is limited to ``max_accel_mps2 dt``, the speed to
   ``max_speed_mps``, and the velocity to what keeps ``ref + v dt`` inside the geofence.
5. **Safety filter** (``avoidance = "safe"``): a discrete control-barrier-function condition on every
   pair, ``closing speed <= gamma (d - d_s)`` with ``d_s = safety_distance_m + safety_margin_m`` and
   ``gamma = barrier_rate_per_s``, checked on the pairs within ``d_s + 2 v_cap / gamma``, where
   ``v_cap`` (the fastest drone's last speed plus one tick of acceleration) also caps every speed
   the filter returns, so pairs farther apart cannot break it. Because the distance of two points moving straight is convex in
   time, this gives ``h(t + dt) >= (1 - gamma dt) h(t)``: references that start ``d_s`` apart never
   come closer than ``d_s``. A pair already closer than ``d_s`` (drones that start on the floor
   between the safety distance and ``d_s`` apart) may not close at all (the bound is clipped at
   0), so it never comes closer than it is, and may still climb or move sideways in parallel. Violations are projected out along the pair's axis (split between the
   two drones; obstacles and inactive drones do not move) in a few Jacobi sweeps; drones still in a
   violating pair are then stopped, which always satisfies the condition. The filter overrides the
   acceleration limit (safety first); ``gamma <= max_accel / max_speed`` keeps its braking within it.
6. **Geofence**: the new reference is clamped into the box of :func:`geofence_bounds`; no setpoint
   leaves it.

``avoidance = "paper"`` runs steps 1, 2, 4, 6 only: the paper's plain potential field.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from swarmpaint.config import SwarmConfig, ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.swarm import pair_kernels, potentials
from swarmpaint.swarm.neighbours import NeighbourList
from swarmpaint.swarm.potentials import Pairs
from swarmpaint.swarm.safety import geofence_bounds

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

log = logging.getLogger(__name__)

FILTER_SWEEPS = 8
PASS_DEADBAND_MPS = 0.005
"""Closing speeds up to this [m/s] get no sidestep (and larger ones this much less): pairs of a
moving formation close at numerically tiny speeds, whose sidesteps would be below a millimetre
per second but would cost a sidestep computation for every pair."""
_FORWARD = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class Setpoints:
    """What to send to the drones: ``positions_m`` ``(n, 3)`` [m] and ``velocities_mps`` ``(n, 3)`` [m/s]."""

    positions_m: FloatArray
    velocities_mps: FloatArray


class SwarmController:
    """Potential-field controller for n drones; see the module docstring for the scheme.

    ``neighbours`` chooses how close pairs are found: ``"kdtree"`` (default, O(n log n)) or
    ``"dense"`` (all pairs, O(n^2), the paper-style baseline of the ``scale`` benchmark). The
    k-d tree's pairs are kept between ticks as a Verlet list (:mod:`swarmpaint.swarm.neighbours`).
    """

    def __init__(self, swarm: SwarmConfig, zone: ZoneConfig, neighbours: str = "kdtree") -> None:
        self.swarm = swarm
        self.zone = zone
        self.neighbours = neighbours
        self._ref: FloatArray | None = None
        self._velocity: FloatArray | None = None
        self._neighbours = NeighbourList()

    @cached_property
    def _bounds(self) -> tuple[FloatArray, FloatArray]:
        """The geofence box of :func:`geofence_bounds`, computed once (the zone is frozen)."""
        return geofence_bounds(self.zone)

    @property
    def references_m(self) -> FloatArray | None:
        """The reference points ``(n, 3)`` [m], or None before the first reset."""
        return None if self._ref is None else self._ref.copy()

    def reset(self, positions_m: npt.ArrayLike) -> None:
        """Start the reference points on ``positions_m`` ``(n, 3)`` with zero velocity."""
        positions = _as_array(positions_m, "positions_m", None)
        lo, hi = self._bounds
        self._ref = np.clip(positions, lo, hi)
        self._velocity = np.zeros_like(positions)
        self._neighbours.clear()

    def step(
        self,
        positions_m: npt.ArrayLike,
        velocities_mps: npt.ArrayLike,
        goals_m: npt.ArrayLike,
        dt_s: float,
        goal_velocities_mps: npt.ArrayLike | None = None,
        obstacles_m: npt.ArrayLike | None = None,
        active: npt.ArrayLike | None = None,
    ) -> Setpoints:
        """One control tick of ``dt_s`` [s]; returns the new setpoints.

        ``positions_m``, ``velocities_mps`` are measured ``(n, 3)`` (the velocities are checked but
        not used: the controller rate-limits its own commanded velocity, which does not jump with
        measurement noise; they stay in the signature so that a controller with velocity feedback
        can take this one's place without changing its callers);
        ``goals_m`` ``(n, 3)`` and
        ``goal_velocities_mps`` ``(n, 3)`` the goals and their velocities; ``obstacles_m`` ``(m, 3)``
        points to keep away from; ``active`` ``(n,)`` bool, False for drones that must stay put
        (their setpoint is their position; they still repel the others).
        """
        pos = _as_array(positions_m, "positions_m", None)
        n = pos.shape[0]
        _as_array(velocities_mps, "velocities_mps", n)
        goals = _as_array(goals_m, "goals_m", n)
        goal_vel = _optional(goal_velocities_mps, "goal_velocities_mps", n)
        obstacles = None if obstacles_m is None else _as_array(obstacles_m, "obstacles_m", None)
        mobile = np.ones(n, bool) if active is None else np.asarray(active, dtype=bool).reshape(n)
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise InputDataError(
                f"control step dt_s must be a positive number of seconds, got {dt_s}"
            )
        if self._ref is None or self._ref.shape != pos.shape:
            self.reset(pos)
        ref = self._follow_drones(pos, mobile)
        velocity = self._command(ref, goals, goal_vel, obstacles, mobile, dt_s)
        return self._commit(ref, pos, velocity, mobile, dt_s)

    def _follow_drones(self, pos: FloatArray, mobile: BoolArray) -> FloatArray:
        assert self._ref is not None
        lo, hi = self._bounds
        ref = pos + _limit_norm(self._ref - pos, self.swarm.leash_m)
        ref[~mobile] = pos[~mobile]
        return np.clip(ref, lo, hi)

    def _command(
        self,
        ref: FloatArray,
        goals: FloatArray,
        goal_vel: FloatArray,
        obstacles: FloatArray | None,
        mobile: BoolArray,
        dt_s: float,
    ) -> FloatArray:
        cfg = self.swarm
        lo, hi = self._bounds
        intent = _limit_norm(goal_vel + cfg.k_a * (np.clip(goals, lo, hi) - ref), cfg.max_speed_mps)
        safe = cfg.avoidance == "safe"
        n = ref.shape[0]
        assert self._velocity is not None
        speed_cap = min(
            cfg.max_speed_mps,
            float(np.max(potentials.norms(self._velocity), initial=0.0))
            + cfg.max_accel_mps2 * dt_s,
        )
        pairs = self._pairs(ref, self._filter_radius_m(speed_cap) if safe else cfg.r0_m, obstacles)
        desired = intent + self._repulsion(ref, pairs, obstacles)
        if safe:
            assert pairs is not None
            desired += self._right_hand_bias(n, pairs, intent)
        change = _limit_norm(desired - self._velocity, cfg.max_accel_mps2 * dt_s)
        velocity = _limit_norm(self._velocity + change, cfg.max_speed_mps)
        velocity = np.clip(velocity, (lo - ref) / dt_s, (hi - ref) / dt_s)
        velocity[~mobile] = 0.0
        if pairs is not None and safe:
            extra = 0 if obstacles is None else obstacles.shape[0]
            weights = np.concatenate([mobile.astype(np.float64), np.zeros(extra)])
            velocity = _limit_norm(self._safety_filter(pairs, velocity, weights), speed_cap)
        return velocity

    def _pairs(
        self, ref: FloatArray, radius_m: float, obstacles: FloatArray | None
    ) -> Pairs | None:
        if self.neighbours != "dense":
            return self._neighbours.pairs(ref, radius_m, obstacles)
        if self.swarm.avoidance == "safe":
            return _dense_pairs(ref, radius_m, obstacles)
        return None

    def _repulsion(
        self, ref: FloatArray, pairs: Pairs | None, obstacles: FloatArray | None
    ) -> FloatArray:
        cfg = self.swarm
        if pairs is None or self.neighbours == "dense":
            return potentials.dense_repulsion(ref, cfg.k_r, cfg.r0_m, obstacles)
        return potentials.repulsion(ref.shape[0], pairs.within(cfg.r0_m), cfg.k_r, cfg.r0_m)

    def _filter_radius_m(self, speed_cap_mps: float) -> float:
        """Pairs farther apart than this cannot close fast enough to need the filter."""
        cfg = self.swarm
        reach = 2.0 * speed_cap_mps / cfg.barrier_rate_per_s
        return max(2.0 * cfg.r0_m, cfg.safety_distance_m + cfg.safety_margin_m + reach)

    def _right_hand_bias(self, n: int, pairs: Pairs, intent: FloatArray) -> FloatArray:
        """Sidestep velocities ``(n, 3)`` of the pairs closer than ``2 r0`` that close on each other.

        Only those pairs get a sidestep; the geometry is computed for them alone.
        """
        cfg = self.swarm
        closing = _closing_speeds(_padded(intent, pairs), pairs) - PASS_DEADBAND_MPS
        fade = np.clip((2.0 * cfg.r0_m - pairs.d_m) / cfg.r0_m, 0.0, 1.0)
        size = cfg.pass_speed_mps * fade * np.clip(closing / cfg.max_speed_mps, 0.0, 1.0)
        passing = np.flatnonzero(size > 0)
        if passing.size == 0:
            return np.zeros((n, 3))
        near = pairs.take(passing)
        side = _right_of(near.u, np.take(size, passing))
        return potentials.scatter_pairs(n, near, side)

    def _safety_filter(self, pairs: Pairs, velocity: FloatArray, weights: FloatArray) -> FloatArray:
        """Velocities ``(n, 3)`` that meet the barrier condition on every pair (module step 5).

        Most ticks no pair breaks the condition. A pair can close no faster than its two speeds
        added, so the check first compares those sums (one number per drone, gathered per pair)
        with each pair's bound and measures the closing speed only of the pairs that could break
        it; when none does, the velocities are returned unchanged (exactly as a check of every
        pair would). Only otherwise are the violations projected out, over every pair.
        """
        bound = self.swarm.barrier_rate_per_s * np.maximum(
            pairs.d_m - self.swarm.safety_distance_m - self.swarm.safety_margin_m, 0.0
        )
        extra = weights.size - velocity.shape[0]
        full = velocity if extra == 0 else np.concatenate([velocity, np.zeros((extra, 3))])
        speed = potentials.norms(full)
        reach = np.take(speed, pairs.i)
        reach += np.take(speed, pairs.j)
        could = np.flatnonzero(reach - bound > 1e-12)
        if could.size == 0:
            return velocity
        if not np.any(_closing_speeds(full, pairs.take(could)) - bound[could] > 1e-12):
            return velocity
        return self._project_violations(pairs, full, bound, weights)[: velocity.shape[0]]

    def _project_violations(
        self, pairs: Pairs, full: FloatArray, bound: FloatArray, weights: FloatArray
    ) -> FloatArray:
        """Jacobi sweeps that project violating closing speeds out, then stop what still violates.

        ``full`` ``(n + m, 3)`` holds the drones' and (zero) obstacle velocities, ``bound`` ``(p,)``
        each pair's allowed closing speed; pairs of two unmovable points are left out.
        """
        share = weights[pairs.i] + weights[pairs.j]
        live = share > 0
        p = pairs if np.all(live) else pairs.select(live)
        bound = np.compress(live, bound)
        share = np.compress(live, share)
        wi, wj = weights[p.i] / share, weights[p.j] / share
        full = full.copy()
        for _ in range(FILTER_SWEEPS):
            excess = _closing_speeds(full, p) - bound
            if not np.any(excess > 1e-12):
                return full
            fix = np.maximum(excess, 0.0)[:, None] * p.u
            count = np.bincount(
                np.concatenate([p.i, p.j])[np.tile(excess > 0, 2)], minlength=full.shape[0]
            )
            relax = 1.0 / np.maximum(count, 1)[:, None]
            full -= potentials.scatter_add(full.shape[0], p.i, fix * wi[:, None]) * relax
            full += potentials.scatter_add(full.shape[0], p.j, fix * wj[:, None]) * relax
        return _stop_violators(p, full, np.maximum(bound, 0.0), weights)

    def _commit(
        self, ref: FloatArray, pos: FloatArray, velocity: FloatArray, mobile: BoolArray, dt_s: float
    ) -> Setpoints:
        lo, hi = self._bounds
        moved = ref + velocity * dt_s
        new_ref = np.clip(moved, lo, hi)
        velocity = np.where(new_ref == moved, velocity, 0.0)
        new_ref[~mobile] = pos[~mobile]
        velocity[~mobile] = 0.0
        self._ref, self._velocity = new_ref, velocity
        return Setpoints(new_ref.copy(), velocity.copy())


def _padded(values: FloatArray, pairs: Pairs) -> FloatArray:
    """``values`` ``(n, 3)`` with zero rows appended for the obstacle points the pairs index."""
    extra = int(pairs.j.max(initial=0)) + 1 - values.shape[0]
    return values if extra <= 0 else np.concatenate([values, np.zeros((extra, 3))])


def _closing_speeds(velocities: FloatArray, pairs: Pairs) -> FloatArray:
    """``(v_i - v_j) . u`` per pair ``(p,)``: how fast each pair closes [m/s]."""
    return pair_kernels.closing_speeds(velocities, pairs.i, pairs.j, pairs.u)


def _stop_violators(
    p: Pairs, full: FloatArray, bound: FloatArray, weights: FloatArray
) -> FloatArray:
    """Stop the movable drones of pairs that still close too fast, until none does."""
    full = full.copy()
    for _ in range(full.shape[0] + 1):
        excess = _closing_speeds(full, p) - bound
        bad = excess > 1e-9
        if not np.any(bad):
            break
        stop = np.zeros(full.shape[0], bool)
        stop[p.i[bad]] = True
        stop[p.j[bad]] = True
        stop &= weights > 0
        if not np.any(stop & np.any(full != 0.0, axis=1)):
            break
        log.debug("safety filter stops %d drone(s) to keep the separation", int(stop.sum()))
        full[stop] = 0.0
    return full


def _right_of(u: FloatArray, size: FloatArray) -> FloatArray:
    """``size`` ``(p,)`` times the horizontal unit vector right of heading ``u`` ``(p, 3)``.

    That unit vector is ``u x z`` normalised, or ``u x x`` normalised for a vertical ``u``.
    """
    horizontal = np.sqrt(u[:, 0] ** 2 + u[:, 1] ** 2)
    side = np.zeros_like(u)
    vertical = horizontal < 1e-6
    if np.any(vertical):
        side[vertical] = np.cross(u[vertical], _FORWARD)
        horizontal[vertical] = potentials.norms(side[vertical])
    scale = size / np.maximum(horizontal, 1e-12)
    side[vertical] *= scale[vertical, None]
    np.multiply(u[:, 1], scale, out=side[:, 0], where=~vertical)
    np.multiply(u[:, 0], -scale, out=side[:, 1], where=~vertical)
    return side


def _dense_pairs(ref: FloatArray, radius_m: float, obstacles: FloatArray | None) -> Pairs:
    points = ref if obstacles is None else np.concatenate([ref, obstacles])
    n = ref.shape[0]
    diff = points[None, :, :] - ref[:, None, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    i, j = np.nonzero(
        (d < radius_m) & (np.arange(points.shape[0])[None, :] > np.arange(n)[:, None])
    )
    return potentials.make_pairs(points, i, j)


def _limit_norm(vectors: FloatArray, limit: float) -> FloatArray:
    return pair_kernels.limit_norms(np.ascontiguousarray(vectors), limit)


def _as_array(values: npt.ArrayLike, name: str, n: int | None) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3 or (n is not None and array.shape[0] != n):
        want = "(n, 3)" if n is None else f"({n}, 3)"
        raise InputDataError(f"{name} must have shape {want}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputDataError(f"{name} contains NaN or infinite values; check the state estimate")
    return array


def _optional(values: npt.ArrayLike | None, name: str, n: int) -> FloatArray:
    return np.zeros((n, 3)) if values is None else _as_array(values, name, n)
