"""Fleet faults: the pre-flight check, drones a backend withdraws, and a backend's land request."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpaint.config import Config
from swarmpaint.errors import FlightError
from swarmpaint.swarm.fleet import Fleet, FleetPhase
from swarmpaint.swarm.safety import layout_problems
from swarmpaint.vehicles.backend import BoolArray, FloatArray, VehicleState
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DT_S = 0.02
CFG = Config().replace("zone", size_x_m=4.0, size_y_m=4.0)


class Faulty:
    """The simulator as a backend that reports problems, withdraws drones and asks to land, as a
    radio backend does when a link drops, a battery runs low or motion capture is lost."""

    def __init__(self, n: int, cfg: Config = CFG) -> None:
        self.inner = QuadrotorSimulator(n, cfg.vehicle, cfg.zone)
        self.preflight: list[str] = []
        self.withdraw: BoolArray = np.zeros(n, dtype=bool)
        self.land_reason: str | None = None
        self.sent_active: list[BoolArray] = []

    @property
    def n_drones(self) -> int:
        return self.inner.n_drones

    @property
    def is_simulated(self) -> bool:
        return True

    def open(self) -> None:
        self.inner.open()

    def problems(self) -> list[str]:
        return list(self.preflight)

    def close(self) -> None:
        self.inner.close()

    def state(self) -> VehicleState:
        s = self.inner.state()
        return VehicleState(
            s.time_s,
            s.positions_m,
            s.velocities_mps,
            s.airborne,
            withdrawn=self.withdraw.copy() if self.withdraw.any() else None,
            land_reason=self.land_reason,
        )

    def send_setpoints(self, p: FloatArray, v: FloatArray, active: BoolArray) -> None:
        self.sent_active.append(active.copy())
        # a withdrawn drone keeps flying on its own: here, it holds where it is
        p = np.where(self.withdraw[:, None], self.inner.state().positions_m, p)
        self.inner.send_setpoints(p, v, active | self.withdraw)

    def advance(self, dt_s: float) -> None:
        self.inner.advance(dt_s)

    def stop_motors(self) -> None:
        self.inner.stop_motors()


def _run_until(fleet: Fleet, done: object, timeout_s: float = 30.0) -> float:
    """Step until ``done()``; returns the smallest separation seen."""
    least = np.inf
    for _ in range(round(timeout_s / DT_S)):
        if done():  # type: ignore[operator]
            return least
        least = min(least, fleet.step(DT_S).min_separation_m)
    raise AssertionError(f"not done after {timeout_s} s; phase {fleet.phase}")


def test_take_off_is_refused_with_one_line_per_backend_problem() -> None:
    backend = Faulty(3)
    backend.preflight = ["udp://a: battery 3.50 V is low", "udp://b: link down"]
    with Fleet(backend, CFG) as fleet:
        with pytest.raises(FlightError) as err:
            fleet.take_off()
        assert fleet.phase is FleetPhase.LANDED
    lines = str(err.value).splitlines()
    assert lines[0].startswith("take-off refused")
    assert lines[1:] == ["  - udp://a: battery 3.50 V is low", "  - udp://b: link down"]


def test_layout_problems_name_drones_outside_the_fence_and_the_closest_pair() -> None:
    positions = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [5.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    lines = layout_problems(positions, CFG)
    assert len(lines) == 2
    assert lines[0].startswith("drone 2 at (5.00, 0.00, 0.00) m is outside the geofence")
    assert lines[1].startswith("drones 0 and 1 are 0.20 m apart")
    assert layout_problems(positions[[0, 3]], CFG) == []


@pytest.mark.parametrize(
    ("policy", "phase"),
    [("hover", FleetPhase.HOVERING), ("land", FleetPhase.LANDING), ("continue", None)],
)
def test_a_withdrawn_drone_is_an_obstacle_and_the_others_follow_the_policy(
    policy: str, phase: FleetPhase | None
) -> None:
    cfg = CFG.replace("swarm", on_drone_lost=policy)
    backend = Faulty(4, cfg)
    with Fleet(backend, cfg) as fleet:
        fleet.take_off()
        _run_until(fleet, lambda: fleet.is_idle)
        fleet.go_to_formation("line", [0.0, 0.0, 1.0], spacing_m=0.6, rotation_rad=1.0)
        fleet.step(DT_S)
        backend.withdraw[1] = True
        fleet.step(DT_S)
        assert fleet.phase is (phase or FleetPhase.FORMATION)
        fleet.step(DT_S)
        assert not backend.sent_active[-1][1]
        assert fleet.state.withdrawn is not None
        assert fleet.state.withdrawn.tolist() == [False, True, False, False]
        if phase is not FleetPhase.LANDING:
            least = _run_until(fleet, lambda: fleet.is_idle)
            assert least >= cfg.swarm.safety_distance_m
            assert not backend.sent_active[-1][1]
            assert backend.sent_active[-1][[0, 2, 3]].all()


def test_when_every_drone_is_withdrawn_the_fleet_lands() -> None:
    backend = Faulty(2)
    with Fleet(backend, CFG) as fleet:
        fleet.take_off()
        _run_until(fleet, lambda: fleet.is_idle)
        backend.withdraw[:] = True
        fleet.step(DT_S)
        assert fleet.phase in (FleetPhase.LANDING, FleetPhase.LANDED)


def test_a_land_request_lands_every_drone() -> None:
    backend = Faulty(3)
    with Fleet(backend, CFG) as fleet:
        fleet.take_off()
        _run_until(fleet, lambda: fleet.is_idle)
        backend.land_reason = "motion capture lost udp://a for 0.40 s"
        fleet.step(DT_S)
        assert fleet.phase is FleetPhase.LANDING
        _run_until(fleet, lambda: fleet.phase is FleetPhase.LANDED)
        assert not fleet.state.airborne.any()


def test_the_operator_screen_names_the_drones_that_are_lost() -> None:
    """The screen showed only "airborne 2 / 4" when drones were lost; the log alone named them."""
    from swarmpaint.session.session import OperatorSession

    backend = Faulty(4)
    with Fleet(backend, CFG) as fleet:
        session = OperatorSession(CFG, fleet)
        fleet.take_off()
        _run_until(fleet, lambda: fleet.phase is FleetPhase.HOVERING)
        assert not any("lost" in w for w in session.snapshot()["status"]["warnings"])
        backend.withdraw[[1, 3]] = True
        fleet.step(DT_S)
        warnings = session.snapshot()["status"]["warnings"]
    assert "drone(s) 1, 3 lost: out of control, kept clear of as obstacles" in warnings
