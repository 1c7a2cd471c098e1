"""A vectorized quadrotor simulator: the first :class:`VehicleBackend` (paper III.E).

Model, per drone, integrated for all drones at once (structure of arrays, no per-drone loop) at a
fixed physics step ``1 / VehicleConfig.physics_rate_hz``:

- a discrete PID (integrating only within 0.1 m of the target, against wind-up) maps the target position (plus feed-forward velocity) to a wanted acceleration
  ``a = kp (p* - p) + kd (v* - v) + ki ∫(p* - p) dt + drag v*``;
- the wanted specific force ``a + g e_z`` gives the commanded roll and pitch (yaw is held at 0),
  its tilt from vertical limited to ``max_tilt_deg`` (20° in the paper) by shrinking its
  horizontal part;
- roll and pitch follow their commands with a first-order lag ``attitude_tau_s``;
- the collective thrust acts along the body z axis, its magnitude is the wanted force projected on
  that axis, limited to ``[0, thrust_to_weight * m g]``;
- linear drag ``-drag_coeff_per_s * v`` and optional random gusts;
- the floor: a drone on the floor stays there (no sliding) until its thrust's vertical part exceeds
  its weight, and nothing goes below z = 0.

Defaults are Crazyflie 2.x-like: 27 g, thrust-to-weight 2.25.
"""

from __future__ import annotations

import logging

import numpy as np
import numpy.typing as npt

from swarmpaint.config import VehicleConfig, ZoneConfig
from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleState, check_setpoints
from swarmpaint.vehicles.clock import Clock, SimClock
from swarmpaint.vehicles.layout import floor_grid

log = logging.getLogger(__name__)

GRAVITY_MPS2 = 9.81
_MIN_LIFT_FRACTION = 0.05
_INTEGRATE_WITHIN_M = 0.1


class QuadrotorSimulator:
    """``n_drones`` simulated quadrotors behind the :class:`VehicleBackend` calls.

    ``start_positions_m`` ``(n, 3)`` defaults to a floor grid (``vehicle.floor_spacing_m`` apart)
    centred in the zone. ``seed`` seeds the gusts. ``clock`` is waited on after each
    :meth:`advance`: :class:`SimClock` (default) runs as fast as the CPU allows, a
    :class:`~swarmpaint.vehicles.clock.WallClock` paces the simulation to real time.
    """

    def __init__(
        self,
        n_drones: int,
        vehicle: VehicleConfig,
        zone: ZoneConfig,
        start_positions_m: npt.ArrayLike | None = None,
        seed: int = 0,
        clock: Clock | None = None,
    ) -> None:
        self._n = n_drones
        self._vehicle = vehicle
        self._zone = zone
        self._start = start_positions_m
        self._seed = seed
        self._clock: Clock = clock if clock is not None else SimClock()
        self._is_open = False

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return self._n

    @property
    def is_simulated(self) -> bool:
        """Always True: nothing real flies."""
        return True

    @property
    def dt_s(self) -> float:
        """The fixed physics step [s]."""
        return 1.0 / self._vehicle.physics_rate_hz

    def problems(self) -> list[str]:
        """None: simulated links, batteries and estimators are always ready."""
        return []

    def open(self) -> None:
        """Allocate the state: every drone at rest at its start position, motors idle."""
        start = self._start_positions()
        n = self._n
        self._p = start.copy()
        self._v = np.zeros((n, 3))
        self._att = np.zeros((n, 2))
        self._integral = np.zeros((n, 3))
        self._thrust = np.zeros(n)
        self._on_floor = start[:, 2] <= 0.0
        self._target_p = start.copy()
        self._target_v = np.zeros((n, 3))
        self._active = np.zeros(n, dtype=bool)
        self._steps = 0
        self._rng = np.random.default_rng(self._seed)
        self._clock_origin_s = self._clock.now_s()
        self._is_open = True
        log.debug("simulator open: %d drones at %.0f Hz physics", n, self._vehicle.physics_rate_hz)

    def close(self) -> None:
        """Stop the motors and release the state."""
        if self._is_open:
            self.stop_motors()
        self._is_open = False

    def __enter__(self) -> QuadrotorSimulator:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def state(self) -> VehicleState:
        """Exact positions and velocities (motion capture is assumed perfect)."""
        self._check_open()
        return VehicleState(
            time_s=self.time_s,
            positions_m=self._p.copy(),
            velocities_mps=self._v.copy(),
            airborne=~self._on_floor,
        )

    @property
    def time_s(self) -> float:
        """Simulated time since :meth:`open` [s]."""
        return self._steps * self.dt_s

    @property
    def thrust_n(self) -> FloatArray:
        """Collective thrust of each drone [N], ``(n,)``, as of the last physics step."""
        return self._thrust * self._vehicle.mass_kg

    @property
    def attitude_rad(self) -> FloatArray:
        """Roll and pitch of each drone [rad], ``(n, 2)``."""
        return self._att.copy()

    @property
    def tilt_rad(self) -> FloatArray:
        """Angle between each drone's thrust axis and the vertical [rad], ``(n,)``."""
        cos_tilt = np.cos(self._att[:, 0]) * np.cos(self._att[:, 1])
        tilt: FloatArray = np.arccos(np.clip(cos_tilt, -1.0, 1.0))
        return tilt

    def send_setpoints(
        self, positions_m: FloatArray, velocities_mps: FloatArray, active: BoolArray
    ) -> None:
        """Targets for the on-board PID; inactive drones idle their motors."""
        self._check_open()
        p, v, a = check_setpoints(self._n, positions_m, velocities_mps, active)
        self._target_p, self._target_v = p, v
        self._integral[~a] = 0.0
        self._active = a

    def stop_motors(self) -> None:
        """Cut every motor now."""
        self._check_open()
        self._active = np.zeros(self._n, dtype=bool)
        self._integral[:] = 0.0

    def advance(self, dt_s: float) -> None:
        """Integrate the physics over ``dt_s`` (whole physics steps), then wait on the clock."""
        self._check_open()
        if not np.isfinite(dt_s) or dt_s < 0:
            raise InputDataError(f"advance needs a finite dt_s >= 0, got {dt_s}")
        target_steps = round((self.time_s + dt_s) / self.dt_s)
        if target_steps > self._steps:
            feed_forward = self._feed_forward()
            for _ in range(target_steps - self._steps):
                self._physics_step(feed_forward)
                self._steps += 1
        self._clock.wait_until(self._clock_origin_s + self.time_s)

    def _feed_forward(self) -> FloatArray:
        """The part of the wanted force that is fixed between setpoints: ``(kd + drag) v*`` plus g."""
        cfg = self._vehicle
        feed_forward = (cfg.kd_per_s + cfg.drag_coeff_per_s) * self._target_v
        feed_forward[:, 2] += GRAVITY_MPS2
        return feed_forward

    def _physics_step(self, feed_forward: FloatArray) -> None:
        """One physics step of every drone; whole-array operations, in place where possible."""
        cfg, dt = self._vehicle, self.dt_s
        idle = None if np.all(self._active) else ~self._active
        force = self._wanted_force(feed_forward)
        att_cmd = _attitude_from_force(force)
        if idle is not None:
            att_cmd[idle] = 0.0
        att_cmd -= self._att
        att_cmd *= dt / (cfg.attitude_tau_s + dt)
        self._att += att_cmd
        axis = _body_z(self._att)
        thrust = np.einsum("ij,ij->i", force, axis)
        np.clip(thrust, 0.0, cfg.thrust_to_weight * GRAVITY_MPS2, out=thrust)
        if idle is not None:
            thrust[idle] = 0.0
        self._thrust = thrust
        accel = axis
        accel *= thrust[:, None]
        accel[:, 2] -= GRAVITY_MPS2
        accel -= cfg.drag_coeff_per_s * self._v
        if cfg.disturbance_mps2 > 0:
            accel += (
                self._rng.normal(0.0, cfg.disturbance_mps2, accel.shape) * ~self._on_floor[:, None]
            )
        self._integrate(accel, dt)

    def _wanted_force(self, feed_forward: FloatArray) -> FloatArray:
        """Specific force [m/s^2] the PID asks for, ``(n, 3)``, tilt-limited."""
        cfg, dt = self._vehicle, self.dt_s
        error = self._target_p - self._p
        near = np.abs(error) < _INTEGRATE_WITHIN_M
        grounded = ~(self._active & ~self._on_floor)
        if np.any(grounded):
            near[grounded] = False
        self._integral += error * near * dt
        lim = cfg.integral_limit_m_s
        np.clip(self._integral, -lim, lim, out=self._integral)
        force = error
        force *= cfg.kp_per_s2
        force -= cfg.kd_per_s * self._v
        force += cfg.ki_per_s3 * self._integral
        force += feed_forward
        np.maximum(force[:, 2], _MIN_LIFT_FRACTION * GRAVITY_MPS2, out=force[:, 2])
        horizontal = np.sqrt(force[:, 0] ** 2 + force[:, 1] ** 2)
        allowed = force[:, 2] * np.tan(np.radians(cfg.max_tilt_deg))
        scale = np.minimum(1.0, allowed / np.maximum(horizontal, 1e-12))
        force[:, 0] *= scale
        force[:, 1] *= scale
        return force

    def _integrate(self, accel: FloatArray, dt: float) -> None:
        """Semi-implicit Euler with floor contact: no sinking, no sliding on the floor."""
        accel *= dt
        self._v += accel
        p = self._v * dt
        p += self._p
        floor = p[:, 2] <= 0.0
        if np.any(floor):
            p[floor, :2] = np.where(self._on_floor[floor, None], self._p[floor, :2], p[floor, :2])
            p[floor, 2] = 0.0
            self._v[floor] = 0.0
        self._p, self._on_floor = p, floor

    def _start_positions(self) -> FloatArray:
        if self._start is None:
            return floor_grid(self._n, self._zone, self._vehicle.floor_spacing_m)
        start = np.array(self._start, dtype=np.float64)
        if start.shape != (self._n, 3) or not np.all(np.isfinite(start)):
            raise InputDataError(
                f"start_positions_m must be finite with shape ({self._n}, 3), got {start.shape}"
            )
        if np.any(start[:, 2] < 0):
            raise InputDataError("start_positions_m must not be below the floor (z >= 0)")
        return start

    def _check_open(self) -> None:
        if not self._is_open:
            raise DeviceError("the simulator is not open: call open() or use it in a with block")


def _attitude_from_force(force: FloatArray) -> FloatArray:
    """Roll and pitch ``(n, 2)`` whose body z axis points along ``force`` (yaw 0)."""
    att = np.empty((force.shape[0], 2))
    np.arctan2(-force[:, 1], np.sqrt(force[:, 0] ** 2 + force[:, 2] ** 2), out=att[:, 0])
    np.arctan2(force[:, 0], force[:, 2], out=att[:, 1])
    return att


def _body_z(att: FloatArray) -> FloatArray:
    """Body z axis in the world frame ``(n, 3)`` for roll, pitch ``(n, 2)`` and yaw 0."""
    cos, sin = np.cos(att), np.sin(att)
    axis = np.empty((att.shape[0], 3))
    np.multiply(sin[:, 1], cos[:, 0], out=axis[:, 0])
    np.negative(sin[:, 0], out=axis[:, 1])
    np.multiply(cos[:, 1], cos[:, 0], out=axis[:, 2])
    return axis
