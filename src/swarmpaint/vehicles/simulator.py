"""A vectorized quadrotor simulator: the first :class:`VehicleBackend` (paper III.E).

Model, per drone, integrated for all drones by one compiled loop (structure of arrays) at a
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

import numba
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
            self._physics_steps(target_steps - self._steps)
            self._steps = target_steps
        self._clock.wait_until(self._clock_origin_s + self.time_s)

    def _feed_forward(self) -> FloatArray:
        """The part of the wanted force that is fixed between setpoints: ``(kd + drag) v*`` plus g."""
        cfg = self._vehicle
        feed_forward = (cfg.kd_per_s + cfg.drag_coeff_per_s) * self._target_v
        feed_forward[:, 2] += GRAVITY_MPS2
        return feed_forward

    def _physics_steps(self, steps: int) -> None:
        """``steps`` physics steps of every drone (:func:`_physics_kernel`)."""
        cfg, dt = self._vehicle, self.dt_s
        # standard normals, scaled in the kernel: the same numbers as normal(0, sd), one pass less
        gusts = (
            self._rng.standard_normal((steps, self._n, 3))
            if cfg.disturbance_mps2 > 0
            else np.zeros((steps, 0, 3))
        )
        _physics_kernel(
            self._p,
            self._v,
            self._att,
            self._integral,
            self._on_floor,
            self._thrust,
            self._target_p,
            self._feed_forward(),
            self._active,
            gusts,
            np.array(
                [
                    dt,
                    cfg.kp_per_s2,
                    cfg.kd_per_s,
                    cfg.ki_per_s3,
                    cfg.integral_limit_m_s,
                    np.tan(np.radians(cfg.max_tilt_deg)),
                    dt / (cfg.attitude_tau_s + dt),
                    cfg.thrust_to_weight * GRAVITY_MPS2,
                    cfg.drag_coeff_per_s,
                    cfg.disturbance_mps2,
                ]
            ),
        )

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


@numba.njit(cache=True)
def _physics_kernel(
    p: FloatArray,
    v: FloatArray,
    att: FloatArray,
    integral: FloatArray,
    on_floor: BoolArray,
    thrust: FloatArray,
    target_p: FloatArray,
    feed_forward: FloatArray,
    active: BoolArray,
    gusts: FloatArray,
    gains: FloatArray,
) -> None:
    """Physics steps of every drone, in place (the model of the module docstring).

    Compiled by numba (a whole-array numpy step made a temporary array per operation and took
    twice as long); each drone runs its steps in turn. The arrays are the simulator's state, ``gusts`` ``(steps, n, 3)``
    (``(steps, 0, 3)`` for none) standard normal draws for each step's random accelerations,
    ``gains`` dt, kp, kd, ki, integral limit, tan(max tilt), attitude lag factor dt / (tau + dt),
    largest specific thrust, drag and the gusts' standard deviation."""
    dt, kp, kd, ki, lim = gains[0], gains[1], gains[2], gains[3], gains[4]
    tan_tilt, lag, max_thrust, drag, gust_sd = gains[5], gains[6], gains[7], gains[8], gains[9]
    gusty = gusts.shape[1] > 0
    for i in range(p.shape[0]):
        for step in range(gusts.shape[0]):
            if active[i] and not on_floor[i]:  # the PID integrates only in flight
                for k in range(3):
                    error = target_p[i, k] - p[i, k]
                    if abs(error) < _INTEGRATE_WITHIN_M:
                        integral[i, k] = min(max(integral[i, k] + error * dt, -lim), lim)
            e = (target_p[i, 0] - p[i, 0], target_p[i, 1] - p[i, 1], target_p[i, 2] - p[i, 2])
            fx = kp * e[0] - kd * v[i, 0] + ki * integral[i, 0] + feed_forward[i, 0]
            fy = kp * e[1] - kd * v[i, 1] + ki * integral[i, 1] + feed_forward[i, 1]
            fz = kp * e[2] - kd * v[i, 2] + ki * integral[i, 2] + feed_forward[i, 2]
            fz = max(fz, _MIN_LIFT_FRACTION * GRAVITY_MPS2)
            scale = min(1.0, fz * tan_tilt / max(np.sqrt(fx**2 + fy**2), 1e-12))
            fx *= scale
            fy *= scale
            roll_cmd, pitch_cmd = 0.0, 0.0
            if active[i]:
                roll_cmd = np.arctan2(-fy, np.sqrt(fx**2 + fz**2))
                pitch_cmd = np.arctan2(fx, fz)
            att[i, 0] += (roll_cmd - att[i, 0]) * lag
            att[i, 1] += (pitch_cmd - att[i, 1]) * lag
            c_roll = np.cos(att[i, 0])
            axis = (np.sin(att[i, 1]) * c_roll, -np.sin(att[i, 0]), np.cos(att[i, 1]) * c_roll)
            f = fx * axis[0] + fy * axis[1] + fz * axis[2]
            f = min(max(f, 0.0), max_thrust) if active[i] else 0.0
            thrust[i] = f
            for k in range(3):
                accel = axis[k] * f
                if k == 2:
                    accel -= GRAVITY_MPS2
                accel -= drag * v[i, k]
                if gusty and not on_floor[i]:
                    accel += gust_sd * gusts[step, i, k]
                v[i, k] += accel * dt
            if p[i, 2] + v[i, 2] * dt <= 0.0:  # the floor: no sinking, no sliding once on it
                if not on_floor[i]:
                    p[i, 0] += v[i, 0] * dt
                    p[i, 1] += v[i, 1] * dt
                p[i, 2] = 0.0
                v[i, 0], v[i, 1], v[i, 2] = 0.0, 0.0, 0.0
                on_floor[i] = True
            else:
                for k in range(3):
                    p[i, k] += v[i, k] * dt
                on_floor[i] = False
