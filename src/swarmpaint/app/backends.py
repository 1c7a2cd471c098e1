"""The backend that ``vehicle.backend`` names: the simulator, Crazyflies over cflib, or the bus.

Commands build their backend here (the app stage, since the bus backend sits above the vehicles),
and the fleet, the session and the mission run unchanged on any of them.
"""

from __future__ import annotations

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError
from swarmpaint.vehicles.backend import VehicleBackend
from swarmpaint.vehicles.clock import Clock
from swarmpaint.vehicles.simulator import QuadrotorSimulator


def drone_count(cfg: Config) -> int:
    """How many drones fly: one per URI for Crazyflies, ``swarm.n_drones`` in the simulator."""
    return len(cfg.crazyflie.uris) if cfg.vehicle.backend == "crazyflie" else cfg.swarm.n_drones


def make_backend(
    cfg: Config, n_drones: int | None = None, seed: int = 0, clock: Clock | None = None
) -> VehicleBackend:
    """The backend of ``cfg.vehicle.backend`` for ``n_drones`` (default :func:`drone_count`).

    ``seed`` and ``clock`` are the simulator's (gusts, pacing); real drones always fly on the
    wall clock. ConfigError when ``n_drones`` is not the number of Crazyflie URIs.
    """
    n = drone_count(cfg) if n_drones is None else n_drones
    if cfg.vehicle.backend == "crazyflie":
        if n != len(cfg.crazyflie.uris):
            raise ConfigError(
                f"{n} drones asked for, but crazyflie.uris lists {len(cfg.crazyflie.uris)}: "
                "give one URI per drone (--uris) and leave --drones out"
            )
        from swarmpaint.vehicles.crazyflie import CrazyflieBackend  # loads cflib

        return CrazyflieBackend(cfg)
    if cfg.vehicle.backend == "bus":
        from swarmpaint.bus.backend import BusBackend  # loads zenoh

        if n != cfg.swarm.n_drones:
            raise ConfigError(
                f"{n} drones asked for, but swarm.n_drones = {cfg.swarm.n_drones}: the nodes on "
                "the bus serve swarm.n_drones drones; set --drones to match"
            )
        return BusBackend(cfg)
    return QuadrotorSimulator(n, cfg.vehicle, cfg.zone, seed=seed, clock=clock)
