"""The vehicle backend protocol: what every fleet of drones (simulated or real) offers the fleet API.

Crazyswarm's idea: one mission script runs unchanged on the simulator and on real drones, because
both sit behind the same calls. State is structure-of-arrays, ``(n_drones, 3)``, world frame
(x right, y away from the operator, z up), SI units (paper II, III.E).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class VehicleState:
    """Every drone's measured state at one instant."""

    time_s: float
    """Backend time [s] (simulated time for the simulator, the radio clock for real drones)."""
    positions_m: FloatArray
    """Position [m; world frame], ``(n, 3)``."""
    velocities_mps: FloatArray
    """Velocity [m/s; world frame], ``(n, 3)``."""
    airborne: BoolArray
    """``(n,)``: True when the drone is off the floor."""
    withdrawn: BoolArray | None = None
    """``(n,)``: drones out of the fleet's control (link lost, landing on a low battery), which
    the fleet keeps clear of at their last position; None when every drone is under control."""
    land_reason: str | None = None
    """Why every drone must land now (e.g. motion capture lost); None while flight can go on."""

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return int(self.positions_m.shape[0])


@runtime_checkable
class VehicleBackend(Protocol):
    """A set of drones that take position setpoints; the simulator and real radios implement it."""

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        ...

    @property
    def is_simulated(self) -> bool:
        """True for a simulation; settings that are unsafe on real drones are refused otherwise."""
        ...

    def open(self) -> None:
        """Connect (radios) or allocate state (simulator)."""
        ...

    def problems(self) -> list[str]:
        """What makes a take-off unsafe now (links, batteries, estimators), one line each."""
        ...

    def close(self) -> None:
        """Disconnect; motors are stopped first."""
        ...

    def state(self) -> VehicleState:
        """The latest measured state."""
        ...

    def send_setpoints(
        self, positions_m: FloatArray, velocities_mps: FloatArray, active: BoolArray
    ) -> None:
        """Target positions ``(n, 3)`` with feed-forward velocities ``(n, 3)``.

        ``active`` ``(n,)``: drones marked False get their motors idled (they should be landed).
        """
        ...

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds pass: the simulator integrates its physics, a radio waits on its clock."""
        ...

    def stop_motors(self) -> None:
        """Cut every motor now (an airborne drone falls)."""
        ...


def check_setpoints(
    n: int, positions_m: FloatArray, velocities_mps: FloatArray, active: BoolArray
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Validated copies of setpoint arrays for ``n`` drones; raises InputDataError on bad shapes."""
    p = np.asarray(positions_m, dtype=np.float64)
    v = np.asarray(velocities_mps, dtype=np.float64)
    a = np.asarray(active, dtype=bool)
    if p.shape != (n, 3) or v.shape != (n, 3) or a.shape != (n,):
        raise InputDataError(
            f"setpoints for {n} drones need positions (n, 3), velocities (n, 3) and active (n,); "
            f"got {p.shape}, {v.shape}, {a.shape}"
        )
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise InputDataError("setpoints must be finite numbers; got NaN or infinity")
    return p, v, a
