"""``swarmpaint bench safety``: randomized missions on the quadrotor simulator, every pair's distance checked.

Each mission (drawn from ``--seed``) takes a swarm of 3 to 1 000 drones off the floor grid and
flies a random sequence of commands through the fleet API (:class:`~swarmpaint.swarm.fleet.Fleet`
on a :class:`~swarmpaint.vehicles.simulator.QuadrotorSimulator` with its simulated clock, so as
fast as the processor allows), then lands:

* ``formation``: a random shape, centre, spacing and turn (the synchronized straight-line
  transitions of CAPT where they are provably clear, the potential field otherwise);
* ``path``: a drawn path (random waypoints at a random speed) flown by a random formation;
* ``hand``: hand-driven poses, the formation moved, turned and spread every tick for a few seconds;
* ``crossing``: the formation turned by pi in one command, each drone keeping its slot, so the
  drones cross through the centre (the hardest case for a potential field).

Most missions are small (3 to 16 drones); every tenth has 17 to 120 drones and one in fifty
201 to ``--max-drones`` (default 1 000), so a 50-mission run stays short. Figures: the minimum
separation over all runs (every tick, every pair), the violations (ticks with a pair closer than
``swarm.safety_distance_m``) and the missions that did not finish (a command not done within its
time, or a refusal), each named with its mission.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from typing import Any

import numpy as np

from swarmpaint.config import Config, ZoneConfig, number_type
from swarmpaint.errors import SwarmPaintError
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.swarm.formations import Shape
from swarmpaint.trajectory.types import TimedPath
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DESCRIPTION = "randomized missions of 3 to 1 000 drones: minimum separation, violations, unfinished"

STEP_KINDS = ("formation", "path", "hand", "crossing")
SPREAD_SHAPES = (Shape.LINE, Shape.CIRCLE, Shape.SQUARE)
"""Shapes whose size grows with n (not the square root): flown by small swarms only."""
SPREAD_SHAPES_MAX = 16
SPACING_RANGE_M = (0.5, 0.8)
HAND_S = 3.0
HAND_SPREAD = 1.25
"""Hand-driven poses spread the formation up to this factor of the step's spacing."""
SETTLE_S = 60.0
"""Time allowed [s] beyond a command's own duration for it to finish; a formation change gets
three crossings of the zone at the speed limit more (a synchronized transition of the longest
path takes 1.875 / 0.8 times its length over the speed limit)."""


@dataclasses.dataclass(frozen=True)
class Step:
    """One command of a mission: its kind and its random draws (shape, centre share, ...)."""

    kind: str
    shape: Shape
    centre: tuple[float, float, float]
    """Centre as shares of the zone's half-widths and of its height."""
    spacing_m: float
    rotation_rad: float
    speed_mps: float = 0.5


@dataclasses.dataclass(frozen=True)
class Mission:
    """A swarm size and its commands."""

    index: int
    n: int
    steps: tuple[Step, ...]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument(
        "--missions", type=number_type(int, 1, 100_000), default=50, metavar="N", help="default 50"
    )
    parser.add_argument(
        "--seed", type=number_type(int, 0, 2**31), default=0, metavar="S", help="default 0"
    )
    parser.add_argument(
        "--max-drones",
        type=number_type(int, 3, 10_000),
        default=1000,
        metavar="N",
        help="upper bound of the largest swarms (one mission in 50 draws 201 to N drones), "
        "default 1000",
    )
    parser.add_argument(
        "--avoidance",
        choices=("safe", "paper"),
        default="safe",
        help="'paper': no safety filter, to see the check catch violations (default safe)",
    )


def make_missions(count: int, seed: int, max_drones: int = 1000) -> list[Mission]:
    """``count`` missions drawn from ``seed`` (module docstring)."""
    rng = np.random.default_rng(seed)
    missions = []
    for index in range(count):
        if index % 50 == 25:
            n = int(rng.integers(min(201, max_drones), max_drones + 1))
        elif index % 10 == 9:
            n = int(rng.integers(min(17, max_drones), min(120, max_drones) + 1))
        else:
            n = int(rng.integers(3, min(16, max_drones) + 1))
        shapes = list(Shape) if n <= SPREAD_SHAPES_MAX else [Shape.GRID, Shape.TRIANGLE]
        kinds = [STEP_KINDS[0], *rng.choice(STEP_KINDS, size=int(rng.integers(1, 3)))]
        steps = tuple(
            Step(
                kind=str(kind),
                shape=Shape(shapes[int(rng.integers(len(shapes)))]),
                centre=(
                    float(rng.uniform(-0.5, 0.5)),
                    float(rng.uniform(-0.5, 0.5)),
                    float(rng.uniform(0.3, 0.7)),
                ),
                spacing_m=float(rng.uniform(*SPACING_RANGE_M)),
                rotation_rad=float(rng.uniform(0.0, 2.0 * math.pi)),
                speed_mps=float(rng.uniform(0.4, 0.8)),
            )
            for kind in kinds
        )
        missions.append(Mission(index, n, steps))
    return missions


def mission_config(mission: Mission, avoidance: str = "safe") -> Config:
    """The default configuration with a zone that holds the mission's largest formation (a hand or
    crossing step keeps the shape flown before it, at its own spacing)."""
    base = Config()
    spacing_m = HAND_SPREAD * max(step.spacing_m for step in mission.steps)
    widest = max(_extent_m(step.shape, mission.n, spacing_m) for step in mission.steps)
    side_m = max(4.0, 1.4 * widest + 2.0, 0.5 * math.ceil(math.sqrt(mission.n)) * 1.5 + 2.0)
    zone = ZoneConfig(size_x_m=side_m, size_y_m=side_m, size_z_m=3.0)
    swarm = dataclasses.replace(base.swarm, avoidance=avoidance)
    return dataclasses.replace(base, zone=zone, swarm=swarm)


def fly_mission(mission: Mission, cfg: Config) -> dict[str, Any]:
    """Fly ``mission``; its least separation [m], violating ticks, and why it did not finish."""
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    least_m, violations = math.inf, 0
    cpu_s = time.process_time()
    sim = QuadrotorSimulator(mission.n, cfg.vehicle, cfg.zone, seed=mission.index)
    fleet = Fleet(sim, cfg)

    def tick() -> None:
        nonlocal least_m, violations
        separation_m = fleet.step(dt_s).min_separation_m
        least_m = min(least_m, separation_m)
        violations += int(separation_m < cfg.swarm.safety_distance_m)

    def until_idle(timeout_s: float) -> None:
        for _ in range(math.ceil(timeout_s / dt_s)):
            if fleet.is_idle:
                return
            tick()
        if not fleet.is_idle:
            raise _UnfinishedError(f"{fleet.phase.value} not done within {timeout_s:.0f} s")

    failure = None
    try:
        fleet.open()
        fleet.take_off()
        until_idle(SETTLE_S)
        fleet.hover()
        for step in mission.steps:
            _fly_step(fleet, step, cfg, tick, until_idle)
        fleet.land()
        until_idle(SETTLE_S)
    except (_UnfinishedError, SwarmPaintError) as exc:
        failure = f"{type(exc).__name__}: {exc}".splitlines()[0]
    finally:
        if failure is not None:
            fleet.emergency_land()
        fleet.close()
    return {
        "mission": mission.index,
        "n": mission.n,
        "steps": [step.kind for step in mission.steps],
        "min_separation_m": round(least_m, 4),
        "violating_ticks": violations,
        "failure": failure,
        "flight_s": round(sim.time_s, 1),
        "cpu_s": round(time.process_time() - cpu_s, 2),
    }


class _UnfinishedError(Exception):
    """A command did not finish within its time."""


def _fly_step(fleet: Fleet, step: Step, cfg: Config, tick: Any, until_idle: Any) -> None:
    centre = _centre_m(step, cfg.zone)
    settle_s = SETTLE_S + 3.0 * cfg.zone.size_x_m / cfg.swarm.max_speed_mps
    if step.kind == "path":
        path = _drawn_path(step, cfg.zone)
        fleet.follow_path(path, step.shape, step.spacing_m, step.rotation_rad)
        until_idle(path.duration_s + settle_s)
        return
    if step.kind != "formation" and fleet.phase.value != "formation":
        fleet.go_to_formation(step.shape, centre, step.spacing_m, step.rotation_rad)
        until_idle(settle_s)
    if step.kind == "formation":
        fleet.go_to_formation(step.shape, centre, step.spacing_m, step.rotation_rad)
    elif step.kind == "crossing":
        fleet.set_formation_pose(centre, step.spacing_m, step.rotation_rad + math.pi)
    else:
        dt_s = 1.0 / cfg.swarm.control_rate_hz
        for k in range(round(HAND_S / dt_s)):
            phase = 2.0 * math.pi * k * dt_s / HAND_S
            moved = centre + 0.5 * np.array([math.sin(phase), 1.0 - math.cos(phase), 0.0])
            spread = step.spacing_m * (1.0 + (HAND_SPREAD - 1.0) * math.sin(phase))
            fleet.set_formation_pose(moved, spread, step.rotation_rad + 0.5 * phase)
            tick()
    until_idle(settle_s)


def _centre_m(step: Step, zone: ZoneConfig) -> np.ndarray:
    return np.array(
        [
            step.centre[0] * zone.size_x_m / 2.0,
            step.centre[1] * zone.size_y_m / 2.0,
            step.centre[2] * zone.size_z_m,
        ]
    )


def _drawn_path(step: Step, zone: ZoneConfig) -> TimedPath:
    """Three random waypoints about the step's centre, joined by straight lines at its speed."""
    rng = np.random.default_rng(int(step.rotation_rad * 1e6))
    points = _centre_m(step, zone) + rng.uniform(-1.0, 1.0, (3, 3)) * [1.0, 1.0, 0.3]
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    t_s = np.concatenate([[0.0], np.cumsum(lengths / step.speed_mps)])
    return TimedPath(t_s, points)


def _extent_m(shape: Shape, n: int, spacing_m: float) -> float:
    """Largest horizontal extent [m] of ``shape`` for ``n`` drones, whatever its turn."""
    if shape is Shape.LINE:
        return n * spacing_m
    if shape is Shape.CIRCLE:
        return spacing_m / max(math.sin(math.pi / max(n, 2)), 1e-9)
    if shape is Shape.SQUARE:
        return math.sqrt(2.0) * math.ceil(n / 4) * spacing_m
    side = math.sqrt(2.0 * n) if shape is Shape.TRIANGLE else math.ceil(math.sqrt(n))
    return math.sqrt(2.0) * side * spacing_m


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Fly every mission; figures measured in this run."""
    count = int(getattr(args, "missions", 50))
    avoidance = str(getattr(args, "avoidance", "safe"))
    missions = make_missions(
        count, int(getattr(args, "seed", 0)), int(getattr(args, "max_drones", 1000))
    )
    rows = [fly_mission(m, mission_config(m, avoidance)) for m in missions]
    least = min((row["min_separation_m"] for row in rows), default=math.inf)
    return {
        "missions": count,
        "avoidance": avoidance,
        "safety_distance_m": Config().swarm.safety_distance_m,
        "drones": [min(r["n"] for r in rows), max(r["n"] for r in rows)],
        "min_separation_m": least,
        "violations": sum(r["violating_ticks"] for r in rows),
        "violating_missions": [r["mission"] for r in rows if r["violating_ticks"]],
        "unfinished": [
            {"mission": r["mission"], "why": r["failure"]} for r in rows if r["failure"]
        ],
        "runs": rows,
    }


def format_text(result: dict[str, Any]) -> str:
    """The summary, then one line per mission that violated or did not finish."""
    lines = [
        f"{result['missions']} missions of {result['drones'][0]} to {result['drones'][1]} drones "
        f"(avoidance {result['avoidance']})",
        f"minimum separation {result['min_separation_m']:.3f} m "
        f"(safety distance {result['safety_distance_m']:.2f} m)",
        f"violations: {result['violations']} ticks in {len(result['violating_missions'])} missions",
        f"unfinished: {len(result['unfinished'])}",
    ]
    for row in result["runs"]:
        if row["violating_ticks"] or row["failure"]:
            lines.append(
                f"  mission {row['mission']} ({row['n']} drones, {'+'.join(row['steps'])}): "
                f"{row['min_separation_m']:.3f} m, {row['violating_ticks']} violating ticks"
                + (f", {row['failure']}" if row["failure"] else "")
            )
    return "\n".join(lines)
