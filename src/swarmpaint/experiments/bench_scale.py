"""``swarmpaint bench scale``: cost of one control + simulation tick as the swarm grows (paper III.D-E).

For n = 10, 100, 1 000, 4 000, 16 000 and 32 000 drones (``--sizes``; the last three are
light-show sizes) hovering in a grid formation 0.6 m apart that turns slowly about its centre
(rim speed at most 0.5 m/s, goal velocities fed forward), it times the swarm controller (k-d
tree neighbours, safety filter, right-hand rule) and the quadrotor simulator (200 Hz physics, so
4 physics steps per 50 Hz control tick) separately, as the median over the timed ticks, and
gives the real-time factor at the configured control rate:
``(1 / control_rate_hz) / (controller + simulator time)``.

The paper's method evaluates the repulsion over all pairs. It is timed too, as the controller with
``neighbours="dense"`` and ``avoidance="paper"``, against the same potential field with k-d tree
neighbours (kept between ticks as a Verlet list; the drones sit on their turning slots), at the sizes where its ``n^2`` distance matrix fits (``n <= --dense-max``, default
2 000: 96 MB); the ratios dense / k-d tree and the growth of each from n to 10 n are reported.
The largest size's tick is split into controller and simulator shares ("where the time goes").

The full loop of a live run is timed too, at every size: the same turning grid flown through the
fleet API (:meth:`~swarmpaint.swarm.fleet.Fleet.step`: goals, controller, simulator, the fleet
state with its minimum separation) and recorded by the mission recorder, as the share of the
control tick it takes; what is left of the tick is the session's and the operator screen's.
All times come from this run on this machine; the full loop also gives its processor time,
which a busy machine does not inflate.

Slot assignment for formation changes is timed too (``--assign-sizes``, default 1 000, 2 000,
4 000, 16 000): :func:`~swarmpaint.swarm.assignment.assign_slots` (exact up to its exact limit,
blocks and regrouping above) on three changes -- the floor grid to a circle and to a grid in the
air, and a grid to a turned, spread grid -- in processor time, with its total squared travel
against the optimum of :func:`scipy.optimize.linear_sum_assignment` on the dense matrix where
that fits (``n <= --optimum-max``, default 2 000). Above the exact limit, the change between
the two grids (both far enough apart for CAPT) is untangled as the fleet does
(:func:`~swarmpaint.swarm.assignment.untangle`), with the closest approach on its synchronized
lines before and after. A caller of :func:`run` whose namespace has no ``assign_sizes`` times
the control loop only.

So is a light show's planning (``--show-sizes``, default 2 000 and 8 000): the bundled
``ring-star-heart`` laid out, assigned and untangled for n drones
(:func:`~swarmpaint.swarm.shows.plan_show`), then checked, the closest approach of every pair
on its transitions included (:func:`~swarmpaint.swarm.shows.check_show`), in processor time:
what ``swarmpaint show check`` and ``fly --show`` spend before take-off.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from swarmpaint.config import Config, ZoneConfig, check_number, number_type
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.experiments.report import MissionRecorder
from swarmpaint.parsing import parse_number
from swarmpaint.swarm.assignment import (
    UNTANGLE_WITHIN_M,
    assign_slots,
    is_exact,
    synchronized_clearance_m,
    total_squared_travel_m2,
    untangle,
)
from swarmpaint.swarm.controller import SwarmController
from swarmpaint.swarm.fleet import Fleet
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.swarm.shows import check_show, load_show, plan_show, show_path
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DESCRIPTION = "ms per control + simulation tick and real-time factor for 10 to 32 000 drones"
FloatArray = npt.NDArray[np.float64]

SPACING_M = 0.6
HEIGHT_M = 1.0
RIM_SPEED_MPS = 0.5
WARMUP_TICKS = 3
TIME_BUDGET_S = 1.0
MAX_TICKS = 100
MIN_TICKS = 5
DEFAULT_SIZES = "10,100,1000,4000,16000,32000"
MAX_SIZE = 1_000_000
"""Largest swarm size the benchmark accepts."""
LINES_CHANGE = "grid -> turned grid"
"""The change whose starts and slots are both far enough apart for CAPT: above the exact limit
its block assignment is untangled, and the closest approach on its lines given before and after."""
DISTANCE_M = Config().swarm.safety_distance_m + Config().swarm.safety_margin_m
"""The distance [m] synchronized lines must keep: safety distance plus margin."""
SHOW = "ring-star-heart"
"""The bundled show whose planning is timed: three keyframes, two transitions of every drone."""
SHOW_SIZES = "2000,8000"
MAX_DENSE = 8000
"""Largest --dense-max and --optimum-max: their n x n matrices take half a gigabyte at 8000
(300 000 asked for 671 GiB)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument(
        "--sizes",
        default=DEFAULT_SIZES,
        metavar="N,N,...",
        help="swarm sizes to time",
    )
    parser.add_argument(
        "--dense-max",
        type=number_type(int, 1, MAX_DENSE),
        default=2000,
        metavar="N",
        help="largest n for all-pairs timing",
    )
    parser.add_argument(
        "--assign-sizes",
        default="1000,2000,4000,16000",
        metavar="N,N,...",
        help="swarm sizes to time slot assignment at",
    )
    parser.add_argument(
        "--optimum-max",
        type=number_type(int, 1, MAX_DENSE),
        default=2000,
        metavar="N",
        help="largest n for the exact optimum (dense matrix)",
    )
    parser.add_argument(
        "--show-sizes",
        default=SHOW_SIZES,
        metavar="N,N,...",
        help=f"swarm sizes to time the planning and check of the show {SHOW} at",
    )


def parse_sizes(text: str, flag: str = "--sizes") -> list[int]:
    """The swarm sizes of ``--sizes N,N,...`` (or ``flag``), all checked before any is timed.

    ConfigError (one line naming the flag and the bad entry) for an entry that is not a whole
    number in ``[1, MAX_SIZE]``, or for a list with no entry.
    """
    sizes = []
    for cell in (c for c in text.split(",") if c.strip()):
        try:
            value = parse_number(cell)
        except InputDataError as exc:
            raise ConfigError(f"{flag}: {exc}; give swarm sizes like 10,100,1000") from None
        sizes.append(int(check_number(flag, value, int, 1, MAX_SIZE)))
    if not sizes:
        raise ConfigError(f"{flag} {text!r} is empty: give swarm sizes like 10,100,1000")
    return sizes


@dataclasses.dataclass(frozen=True)
class Scene:
    """A rotating grid formation of ``n`` drones in a zone big enough for it."""

    n: int
    cfg: Config
    omega_rad_s: float

    @classmethod
    def make(cls, n: int) -> Scene:
        base = Config()
        side_m = math.ceil(math.sqrt(n)) * SPACING_M * 1.5 + 2.0
        zone = ZoneConfig(size_x_m=side_m, size_y_m=side_m, size_z_m=3.0)
        radius_m = math.ceil(math.sqrt(n)) * SPACING_M / math.sqrt(2.0)
        omega = min(0.2, RIM_SPEED_MPS / max(radius_m, 1e-9))
        return cls(n, dataclasses.replace(base, zone=zone), omega)

    def goals(self, t_s: float) -> tuple[FloatArray, FloatArray]:
        """Slots at ``t_s`` and their velocities ``(n, 3)``."""
        centre = np.array([0.0, 0.0, HEIGHT_M])
        slots = formation_slots(Shape.GRID, self.n, centre, SPACING_M, self.omega_rad_s * t_s)
        velocity = np.cross([0.0, 0.0, self.omega_rad_s], slots - centre)
        return slots, velocity


def _median_ms(tick: Callable[[int], tuple[float, ...]]) -> tuple[list[float], int]:
    """Median [ms] of each part ``tick(k)`` reports [s], after a warm-up, within the time budget."""
    for k in range(WARMUP_TICKS):
        tick(k)
    parts: list[tuple[float, ...]] = []
    started = time.perf_counter()
    while len(parts) < MIN_TICKS or (
        len(parts) < MAX_TICKS and time.perf_counter() - started < TIME_BUDGET_S
    ):
        parts.append(tick(WARMUP_TICKS + len(parts)))
    return [1e3 * float(m) for m in np.median(np.array(parts), axis=0)], len(parts)


def time_closed_loop(scene: Scene) -> dict[str, Any]:
    """Controller and simulator time per tick, flying the scene in closed loop."""
    cfg, n = scene.cfg, scene.n
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    start, _ = scene.goals(0.0)
    controller = SwarmController(cfg.swarm, cfg.zone)
    active = np.ones(n, bool)
    with QuadrotorSimulator(n, cfg.vehicle, cfg.zone, start_positions_m=start) as sim:
        sim.send_setpoints(start, np.zeros_like(start), active)

        def tick(k: int) -> tuple[float, float]:
            state = sim.state()
            goals, goal_vel = scene.goals(k * dt_s)
            t0 = time.perf_counter()
            out = controller.step(state.positions_m, state.velocities_mps, goals, dt_s, goal_vel)
            t1 = time.perf_counter()
            sim.send_setpoints(out.positions_m, out.velocities_mps, active)
            sim.advance(dt_s)
            return t1 - t0, time.perf_counter() - t1

        (controller_ms, sim_ms), ticks = _median_ms(tick)
    total_ms = controller_ms + sim_ms
    return {
        "n": n,
        "ticks": ticks,
        "controller_ms": round(controller_ms, 3),
        "simulator_ms": round(sim_ms, 3),
        "total_ms": round(total_ms, 3),
        "real_time_factor": round(1e3 * dt_s / total_ms, 2),
    }


def time_full_loop(scene: Scene) -> dict[str, Any]:
    """Fleet step and recording time per tick, flying the scene through the fleet API."""
    cfg, n = scene.cfg, scene.n
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    start, _ = scene.goals(0.0)
    centre = np.array([0.0, 0.0, HEIGHT_M])
    recorder = MissionRecorder(cfg.swarm.safety_distance_m, cfg.zone)
    fleet = Fleet(QuadrotorSimulator(n, cfg.vehicle, cfg.zone, start_positions_m=start), cfg)
    fleet.open()
    fleet.take_off(HEIGHT_M)
    fleet.hover()
    fleet.go_to_formation(Shape.GRID, centre, SPACING_M)

    def tick(k: int) -> tuple[float, float, float]:
        fleet.set_formation_pose(centre, SPACING_M, scene.omega_rad_s * k * dt_s)
        cpu_s = time.process_time()
        t0 = time.perf_counter()
        state = fleet.step(dt_s)
        t1 = time.perf_counter()
        recorder.record(state)
        return t1 - t0, time.perf_counter() - t1, time.process_time() - cpu_s

    (step_ms, record_ms, cpu_ms), ticks = _median_ms(tick)
    fleet.emergency_land()
    fleet.close()
    total_ms = step_ms + record_ms
    return {
        "n": n,
        "ticks": ticks,
        "fleet_step_ms": round(step_ms, 3),
        "recording_ms": round(record_ms, 3),
        "total_ms": round(total_ms, 3),
        "cpu_ms": round(cpu_ms, 3),
        "tick_share": round(total_ms / (1e3 * dt_s), 3),
    }


def time_paper_field(scene: Scene, neighbours: str) -> float:
    """Controller time per tick [ms] of the plain potential field with the given neighbour search."""
    cfg = scene.cfg
    swarm = dataclasses.replace(cfg.swarm, avoidance="paper")
    controller = SwarmController(swarm, cfg.zone, neighbours=neighbours)
    dt_s = 1.0 / cfg.swarm.control_rate_hz

    def tick(k: int) -> tuple[float]:
        goals, goal_vel = scene.goals(k * dt_s)
        t0 = time.perf_counter()
        controller.step(goals, goal_vel, goals, dt_s, goal_vel)
        return (time.perf_counter() - t0,)

    (ms,), _ = _median_ms(tick)
    return ms


def formation_changes(n: int) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Start and slot sets ``(n, 3)`` of the timed formation changes, by name."""
    floor = formation_slots(Shape.GRID, n, np.zeros(3), 0.5)
    floor += np.random.default_rng(n).normal(0.0, 0.02, floor.shape)
    grid = formation_slots(Shape.GRID, n, [0.0, 0.0, 2.0], SPACING_M)
    return {
        "floor grid -> circle": (floor, formation_slots(Shape.CIRCLE, n, [3.0, 1.0, 3.0], 0.6)),
        "floor grid -> grid": (floor, formation_slots(Shape.GRID, n, [1.0, 2.0, 2.0], 0.8)),
        "grid -> turned grid": (
            grid,
            formation_slots(Shape.GRID, n, [0.5, 0.0, 2.5], 1.3 * SPACING_M, 0.52),
        ),
    }


def _untangled(starts: FloatArray, goals: FloatArray) -> dict[str, Any]:
    """Closest approach [m] on the synchronized lines of a block assignment, before and after
    :func:`~swarmpaint.swarm.assignment.untangle`, and the processor seconds it takes."""
    cpu_s = time.process_time()
    untangled = goals[untangle(starts, goals, UNTANGLE_WITHIN_M)]
    untangle_s = time.process_time() - cpu_s
    return {
        "closest_m": round(synchronized_clearance_m(starts, goals, DISTANCE_M), 3),
        "untangle_s": round(untangle_s, 3),
        "untangled_closest_m": round(synchronized_clearance_m(starts, untangled, DISTANCE_M), 3),
    }


def time_assignment(n: int, optimum_max: int) -> list[dict[str, Any]]:
    """Processor time and total squared travel of each formation change, ours and optimal."""
    rows = []
    for name, (starts, slots) in formation_changes(n).items():
        cpu_s = time.process_time()
        perm = assign_slots(starts, slots)
        ours_s = time.process_time() - cpu_s
        ours = total_squared_travel_m2(starts, slots, perm)
        row: dict[str, Any] = {
            "n": n,
            "change": name,
            "ours_s": round(ours_s, 3),
            "ours_m2": round(ours, 1),
            "optimum_s": None,
            "optimum_m2": None,
            "gap": None,
        }
        if name == LINES_CHANGE and not is_exact(n):
            row.update(_untangled(starts, slots[perm]))
        if n <= optimum_max:
            cpu_s = time.process_time()
            _, cols = linear_sum_assignment(cdist(starts, slots, "sqeuclidean"))
            row["optimum_s"] = round(time.process_time() - cpu_s, 3)
            best = total_squared_travel_m2(starts, slots, cols)
            row["optimum_m2"] = round(best, 1)
            row["gap"] = round(ours / best - 1.0, 4) if best > 0 else 0.0
        rows.append(row)
    return rows


def time_show(n: int) -> dict[str, Any]:
    """Processor seconds to plan and to check SHOW for ``n`` drones, and its closest approach."""
    show = load_show(show_path(SHOW))
    cpu_s = time.process_time()
    plan = plan_show(show, n)
    plan_s = time.process_time() - cpu_s
    cpu_s = time.process_time()
    check = check_show(show, n, Config(), plan)
    check_s = time.process_time() - cpu_s
    return {
        "n": n,
        "show": SHOW,
        "plan_s": round(plan_s, 3),
        "check_s": round(check_s, 3),
        "clearance_m": min(k.clearance_m for k in check.keyframes),  # at most needed_m
        "needed_m": check.need_m,
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Time every size; figures measured in this run."""
    sizes = parse_sizes(str(getattr(args, "sizes", DEFAULT_SIZES)))
    dense_max = int(getattr(args, "dense_max", 2000))
    assign_text = getattr(args, "assign_sizes", None)
    assign_sizes = [] if assign_text is None else parse_sizes(str(assign_text), "--assign-sizes")
    optimum_max = int(getattr(args, "optimum_max", 2000))
    show_text = getattr(args, "show_sizes", None)
    show_sizes = [] if show_text is None else parse_sizes(str(show_text), "--show-sizes")
    rows, loops, paper = [], [], []
    for n in sizes:
        scene = Scene.make(n)
        rows.append(time_closed_loop(scene))
        loops.append(time_full_loop(scene))
        kdtree_ms = time_paper_field(scene, "kdtree")
        dense_ms = time_paper_field(scene, "dense") if n <= dense_max else None
        paper.append(
            {
                "n": n,
                "kdtree_ms": round(kdtree_ms, 3),
                "dense_ms": None if dense_ms is None else round(dense_ms, 3),
                "dense_over_kdtree": None if dense_ms is None else round(dense_ms / kdtree_ms, 2),
            }
        )
    return {
        "control_rate_hz": Config().swarm.control_rate_hz,
        "closed_loop": rows,
        "time_split": _time_split(rows),
        "full_loop": loops,
        "paper_field": paper,
        "growth_10x": _growth(paper),
        "assignment": [row for n in assign_sizes for row in time_assignment(n, optimum_max)],
        "show": [time_show(n) for n in show_sizes],
    }


def _time_split(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Where one tick's time goes at the largest size: controller vs simulator shares."""
    if not rows:
        return None
    big = max(rows, key=lambda row: row["n"])
    total = big["controller_ms"] + big["simulator_ms"]
    share = big["controller_ms"] / total if total > 0 else 0.0
    return {
        "n": big["n"],
        "controller_share": round(share, 3),
        "simulator_share": round(1.0 - share, 3),
    }


def _growth(paper: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Time ratio from n to 10 n for both neighbour searches, where both sizes were timed."""
    by_n = {row["n"]: row for row in paper}
    out = []
    for n, row in by_n.items():
        big = by_n.get(10 * n)
        if big is None:
            continue
        dense = None
        if row["dense_ms"] and big["dense_ms"]:
            dense = round(big["dense_ms"] / row["dense_ms"], 1)
        out.append(
            {"from_n": n, "kdtree": round(big["kdtree_ms"] / row["kdtree_ms"], 1), "dense": dense}
        )
    return out


def format_text(result: dict[str, Any]) -> str:
    """Tables of the timings."""
    lines = [
        f"closed loop at {result['control_rate_hz']:.0f} Hz (controller: k-d tree + safety filter; "
        "simulator: 200 Hz physics)",
        f"{'n':>6} {'controller ms':>13} {'simulator ms':>12} {'total ms':>9} {'x real time':>11}",
    ]
    for r in result["closed_loop"]:
        lines.append(
            f"{r['n']:6d} {r['controller_ms']:13.3f} {r['simulator_ms']:12.3f} "
            f"{r['total_ms']:9.3f} {r['real_time_factor']:11.2f}"
        )
    split = result.get("time_split")
    if split:
        big = max(result["closed_loop"], key=lambda row: row["n"])
        lines.append(
            f"where the time goes at n = {split['n']}: controller "
            f"{100 * split['controller_share']:.0f} % ({big['controller_ms']:.1f} ms), simulator "
            f"{100 * split['simulator_share']:.0f} % ({big['simulator_ms']:.1f} ms)"
        )
    lines += [
        "",
        "full loop: fleet step (goals, controller, simulator, state) + mission recording "
        "(cpu: processor time, the same as the total on an idle machine)",
        f"{'n':>6} {'fleet step ms':>13} {'recording ms':>12} {'total ms':>9} {'cpu ms':>7} "
        f"{'of tick':>8}",
    ]
    for r in result.get("full_loop", []):
        lines.append(
            f"{r['n']:6d} {r['fleet_step_ms']:13.3f} {r['recording_ms']:12.3f} "
            f"{r['total_ms']:9.3f} {r['cpu_ms']:7.3f} {100 * r['tick_share']:7.0f}%"
        )
    lines += ["", "paper's potential field: all pairs (dense) vs k-d tree neighbours, ms per tick"]
    lines.append(f"{'n':>6} {'k-d tree':>9} {'dense':>9} {'dense/kd':>9}")
    for r in result["paper_field"]:
        dense = "-" if r["dense_ms"] is None else f"{r['dense_ms']:.3f}"
        ratio = "-" if r["dense_over_kdtree"] is None else f"{r['dense_over_kdtree']:.2f}"
        lines.append(f"{r['n']:6d} {r['kdtree_ms']:9.3f} {dense:>9} {ratio:>9}")
    for g in result["growth_10x"]:
        dense = "-" if g["dense"] is None else f"{g['dense']}x"
        lines.append(
            f"n {g['from_n']} -> {10 * g['from_n']}: k-d tree {g['kdtree']}x, dense {dense}"
        )
    lines.append("'-': all-pairs matrix too big for this machine (see --dense-max)")
    lines += [
        "",
        "slot assignment (least total squared travel), processor seconds; gap: ours / optimum - 1",
        f"{'n':>6} {'change':<22} {'ours s':>7} {'optimum s':>9} {'gap':>8}",
    ]
    for r in result.get("assignment", []):
        best = "-" if r["optimum_s"] is None else f"{r['optimum_s']:.3f}"
        gap = "-" if r["gap"] is None else f"{100 * r['gap']:.2f}%"
        lines.append(f"{r['n']:6d} {r['change']:<22} {r['ours_s']:7.3f} {best:>9} {gap:>8}")
    lines.append("'-': optimum not computed above --optimum-max (its dense matrix grows as n^2)")
    untangled = [r for r in result.get("assignment", []) if "untangle_s" in r]
    if untangled:
        lines += [
            "",
            f"{LINES_CHANGE} above the exact limit: closest approach on the synchronized lines "
            f"(at most the {DISTANCE_M:.2f} m they must keep), blocks and untangled",
            f"{'n':>6} {'blocks m':>9} {'untangle s':>10} {'untangled m':>11}",
        ]
        for r in untangled:
            lines.append(
                f"{r['n']:6d} {r['closest_m']:9.3f} {r['untangle_s']:10.3f} "
                f"{r['untangled_closest_m']:11.3f}"
            )
    if result.get("show"):
        lines += [
            "",
            f"light show {SHOW} (3 keyframes) before take-off, processor seconds: plan (layout, "
            "assignment, untangling), check (every pair's closest approach on the way)",
            f"{'n':>6} {'plan s':>7} {'check s':>8} {'clear m':>8}",
        ]
        for r in result["show"]:
            clear = r["clearance_m"]
            clear_text = f">={clear:.2f}" if clear >= r["needed_m"] else f"{clear:.3f}"
            lines.append(f"{r['n']:6d} {r['plan_s']:7.3f} {r['check_s']:8.3f} {clear_text:>8}")
    return "\n".join(lines)
