"""``swarmpaint bench crossing``: the paper's tuning test of the potential field (paper III.D).

Two groups of drones, each a line abreast 0.6 m apart at 1 m height, fly straight timed paths that
intersect; their goals move at ``--speed`` (default ``trajectory.speed_mps``, 0.3 m/s) along the
paths. Scenario ``cross`` has the paths meet at a
right angle (the paper's test: with k_r = 30, k_a = 1, r0 = 0.45 m its drones came within 0.36 m);
``head_on`` sends the groups straight at each other, every drone exactly at its counterpart (an exact
symmetric swap, the hardest case for a potential field). Each runs with the paper's plain potential
field (``avoidance = "paper"``) and with ours (safety filter + right-hand rule), on the quadrotor
simulator (tilt-limited PID, 200 Hz physics) or on perfect kinematic vehicles.

Figures per run: minimum separation [m], control ticks with a pair closer than the safety distance,
mean and maximum tracking error [m] (distance of each drone from its moving goal), and the time to
complete [s] (every drone within 0.05 m of its final goal), or null when it did not within the
time limit (path duration + 20 s).
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config, ZoneConfig, cli_type, number_type
from swarmpaint.swarm.controller import SwarmController
from swarmpaint.swarm.safety import min_separation_m
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DESCRIPTION = (
    "two groups of drones on crossing paths: separation, tracking error, time (paper III.D)"
)
FloatArray = npt.NDArray[np.float64]

PAPER_MIN_SEPARATION_M = 0.36
GROUP_SPACING_M = 0.6
PATH_LENGTH_M = 4.0
HEIGHT_M = 1.0
DONE_WITHIN_M = 0.05
EXTRA_TIME_S = 20.0
SCENARIOS = ("cross", "head_on")
METHODS = ("paper", "safe")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument(
        "--drones-per-group",
        type=number_type(int, 1, 10_000),
        default=3,
        metavar="N",
        help="default 3",
    )
    parser.add_argument(
        "--speed",
        type=cli_type("trajectory.speed_mps"),
        default=None,
        metavar="MPS",
        help="goal speed [m/s] (trajectory.speed_mps)",
    )
    parser.add_argument(
        "--vehicles",
        choices=("sim", "kinematic"),
        default="sim",
        help="vehicle model (default sim)",
    )


def scenario(name: str, per_group: int) -> tuple[FloatArray, FloatArray]:
    """Start and final goal positions ``(2 N, 3)`` of the two groups."""
    offsets = (np.arange(per_group) - (per_group - 1) / 2.0) * GROUP_SPACING_M
    half = PATH_LENGTH_M / 2.0
    a = np.column_stack([np.full(per_group, -half), offsets, np.full(per_group, HEIGHT_M)])
    if name == "cross":
        b = np.column_stack([offsets, np.full(per_group, -half), np.full(per_group, HEIGHT_M)])
        b_goal = b + np.array([0.0, PATH_LENGTH_M, 0.0])
    else:
        b = a + np.array([PATH_LENGTH_M, 0.0, 0.0])
        b_goal = a
    a_goal = a + np.array([PATH_LENGTH_M, 0.0, 0.0])
    return np.vstack([a, b]), np.vstack([a_goal, b_goal])


@dataclasses.dataclass
class _Meter:
    """Running figures of one flight."""

    safety_distance_m: float
    closest_m: float = float("inf")
    violation_ticks: int = 0
    errors_m: list[FloatArray] = dataclasses.field(default_factory=list)

    def add(self, positions_m: FloatArray, goals_m: FloatArray) -> None:
        separation_m = min_separation_m(positions_m)
        self.closest_m = min(self.closest_m, separation_m)
        self.violation_ticks += separation_m < self.safety_distance_m
        self.errors_m.append(np.linalg.norm(positions_m - goals_m, axis=1))

    def figures(self, path_s: float, done_s: float | None) -> dict[str, Any]:
        flat = np.concatenate(self.errors_m)
        return {
            "min_separation_m": round(self.closest_m, 4),
            "separation_violation_ticks": self.violation_ticks,
            "mean_tracking_error_m": round(float(flat.mean()), 4),
            "max_tracking_error_m": round(float(flat.max()), 4),
            "path_duration_s": round(path_s, 3),
            "time_to_complete_s": None if done_s is None else round(done_s, 3),
        }


def _goals_at(
    t_s: float, start: FloatArray, final: FloatArray, speed_mps: float
) -> tuple[FloatArray, FloatArray]:
    """Goals ``(n, 3)`` moving from start to final at ``speed_mps``, and their velocities."""
    travel = final - start
    length = np.linalg.norm(travel, axis=1, keepdims=True)
    heading = travel / length
    along = np.minimum(speed_mps * t_s, length)
    return start + along * heading, np.where(along < length, speed_mps * heading, 0.0)


def fly(
    start: FloatArray, final: FloatArray, cfg: Config, speed_mps: float, vehicles: str
) -> dict[str, Any]:
    """Fly one run with ``cfg.swarm`` and measure it."""
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    path_s = float(np.linalg.norm(final - start, axis=1).max()) / speed_mps
    controller = SwarmController(cfg.swarm, cfg.zone)
    meter = _Meter(cfg.swarm.safety_distance_m)
    pos, vel, done_s = start.copy(), np.zeros_like(start), None
    active = np.ones(start.shape[0], bool)
    with QuadrotorSimulator(start.shape[0], cfg.vehicle, cfg.zone, start_positions_m=start) as sim:
        for k in range(int((path_s + EXTRA_TIME_S) / dt_s)):
            goals, goal_vel = _goals_at(k * dt_s, start, final, speed_mps)
            out = controller.step(pos, vel, goals, dt_s, goal_velocities_mps=goal_vel)
            pos, vel = out.positions_m, out.velocities_mps
            if vehicles == "sim":
                sim.send_setpoints(pos, vel, active)
                sim.advance(dt_s)
                state = sim.state()
                pos, vel = state.positions_m, state.velocities_mps
            meter.add(pos, goals)
            if k * dt_s >= path_s and np.all(np.linalg.norm(pos - final, axis=1) < DONE_WITHIN_M):
                done_s = k * dt_s
                break
    return meter.figures(path_s, done_s)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Every scenario with both methods; figures measured in this run."""
    cfg = Config()
    per_group = int(getattr(args, "drones_per_group", 3))
    speed = getattr(args, "speed", None) or cfg.trajectory.speed_mps
    vehicles = str(getattr(args, "vehicles", "sim"))
    zone = ZoneConfig(size_x_m=8.0, size_y_m=8.0, size_z_m=3.0, margin_m=cfg.zone.margin_m)
    runs = []
    for name in SCENARIOS:
        start, final = scenario(name, per_group)
        for method in METHODS:
            swarm = dataclasses.replace(cfg.swarm, avoidance=method)
            run_cfg = dataclasses.replace(cfg, zone=zone, swarm=swarm)
            figures = fly(start, final, run_cfg, speed, vehicles)
            runs.append({"scenario": name, "method": method, **figures})
    return {
        "drones_per_group": per_group,
        "speed_mps": speed,
        "vehicles": vehicles,
        "k_a": cfg.swarm.k_a,
        "k_r": cfg.swarm.k_r,
        "r0_m": cfg.swarm.r0_m,
        "safety_distance_m": cfg.swarm.safety_distance_m,
        "paper_min_separation_m": PAPER_MIN_SEPARATION_M,
        "runs": runs,
    }


def format_text(result: dict[str, Any]) -> str:
    """A table of the runs."""
    lines = [
        f"crossing: 2 x {result['drones_per_group']} drones, goals at {result['speed_mps']} m/s, "
        f"{result['vehicles']} vehicles, k_a={result['k_a']}, k_r={result['k_r']}, "
        f"r0={result['r0_m']} m (paper: min separation {result['paper_min_separation_m']} m)",
        f"{'scenario':9} {'method':6} {'min sep m':>9} {'<safe ticks':>11} {'mean err m':>10} "
        f"{'max err m':>9} {'path s':>7} {'done s':>7}",
    ]
    for r in result["runs"]:
        done = "-" if r["time_to_complete_s"] is None else f"{r['time_to_complete_s']:.2f}"
        lines.append(
            f"{r['scenario']:9} {r['method']:6} {r['min_separation_m']:9.3f} "
            f"{r['separation_violation_ticks']:11d} {r['mean_tracking_error_m']:10.3f} "
            f"{r['max_tracking_error_m']:9.3f} {r['path_duration_s']:7.2f} {done:>7}"
        )
    lines.append(f"safety distance: {result['safety_distance_m']} m; '-' = did not complete")
    return "\n".join(lines)
