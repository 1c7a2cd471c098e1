"""``swarmpaint bench tracing``: Table I of the paper (tracing accuracy) as a reproducible benchmark.

For each shape (square, circle, triangle; 1 m; and a random smooth free curve in the same box) the
hand model of :mod:`.tracing_model` draws ``--trials`` attempts at 30 fps. Every attempt goes
through the same pipeline (:func:`~swarmpaint.trajectory.processing.process_path`: smooth, Eq. 1,
geofence, 5 cm spacing, timing at 0.3 m/s) with each smoother: ``none`` (the raw drawn path, only
resampled), ``paper`` (alpha-beta, 0.7) and every other method. The *assisted* row is what the
operator session flies when the shape assist's suggestion is taken: the stroke goes through
:func:`~swarmpaint.session.shape_assist.fit_shape` (:func:`~swarmpaint.trajectory.shapes.fit_stroke`
in the flight plane, default configuration); a recognised shape is flown as fitted (the pipeline
without smoothing), a free curve as drawn with our smoother. The kinds it recognised, per true
shape, make the confusion table. Error against the true shape is the distance from each
path point to the nearest point of the true polyline; per attempt its max, mean and RMS, averaged
over attempts (the paper averages its participants' attempts the same way). Then a simulated
Crazyflie (:class:`~swarmpaint.vehicles.simulator.QuadrotorSimulator` driven by
:class:`~swarmpaint.swarm.fleet.Fleet`) flies the paper's and our processed path of the first
``--fly`` attempts, and the path it actually flew is scored the same way.

Last, the time :func:`~swarmpaint.trajectory.processing.process_path` takes with each smoother on
the longest drawing a path holds (:data:`~swarmpaint.trajectory.types.MAX_PATH_POINTS` samples of
the hand model drawing a square for about three minutes; best of :data:`TIMING_REPEATS`): the work
the control loop waits for when the operator screen sends a mouse path or the operator draws.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from swarmpaint.config import Config, number_type
from swarmpaint.experiments import template_recogniser
from swarmpaint.experiments.tracing_model import (
    INPUT_MODELS,
    TABLE_I_SHAPES,
    HandModel,
    Trace,
    TraceShape,
    shape_polyline,
    simulate_trace,
)
from swarmpaint.session.shape_assist import fit_shape
from swarmpaint.study.scoring import distance_stats
from swarmpaint.swarm.fleet import Fleet, FleetPhase
from swarmpaint.trajectory.processing import (
    METHODS,
    RECOMMENDED_METHOD,
    arc_length,
    process_path,
    resample_uniform,
    screen_to_world,
    world_to_screen,
)
from swarmpaint.trajectory.shapes import ShapeKind, distances_to_polyline
from swarmpaint.trajectory.types import MAX_PATH_POINTS, TimedPath
from swarmpaint.vehicles.simulator import QuadrotorSimulator

DESCRIPTION = "Table I: tracing error of raw, paper and our smoothing, and of the flown path"

METRICS = ("max_m", "mean_m", "rmse_m")
FLIGHT_SPACING_M = 0.01
"""The flown track is resampled at this arc-length step before scoring, like the drawn paths."""
BOUND_SAMPLES = 200
"""Samples of the stroke and of the true shape in the least-squares fit of the bound row."""
ASSIST_GOAL_M = 0.031
"""Mean error the assisted path should reach on Table I's shapes: the paper's mouse (Table I)."""
GRID_M = 0.5
"""``trajectory.snap_grid_m`` of the *assisted, grid* row: the tracing task's 1 m patterns, centred
1 m above the floor, have the edges of their bounding boxes on this grid's lines."""
OFF_GRID_SIZE_M = 0.75
OFF_GRID_CENTER_M = (0.5, 0.0, 1.0)
"""Size and centre of the patterns of the off-grid check: every edge of their boxes and every
size 12.5 cm from the grid's lines and multiples, beyond what the grid snaps (5 cm for a place,
7.5 cm for a size), so whatever the grid changes there is its price."""
TIMING_REPEATS = 5
"""Runs of each smoother on the longest path; the fastest is reported (the least disturbed)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--seed``, ``--trials``, ``--fly``, ``--method``."""
    parser.add_argument(
        "--seed",
        type=number_type(int, 0, 2**32 - 1),
        default=0,
        help="seed of the hand model (default 0)",
    )
    parser.add_argument(
        "--trials",
        type=number_type(int, 1, 10_000),
        default=10,
        help="attempts per shape (default 10)",
    )
    parser.add_argument(
        "--fly",
        type=number_type(int, 0, 10_000),
        default=1,
        help="attempts per shape flown by the simulator (default 1)",
    )
    parser.add_argument(
        "--input",
        choices=tuple(INPUT_MODELS),
        default="hand",
        help="drawing input to model: the hand in the air at Table I's pace (default), a hand "
        "drawing 3.5 times faster ('fast'), or the paper's mouse baseline",
    )
    parser.add_argument(
        "--method",
        default=RECOMMENDED_METHOD,
        choices=[m for m in METHODS if m not in ("paper", "none")],
        help=f"our smoother (default {RECOMMENDED_METHOD})",
    )


def _mean_stats(rows: list[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.mean([r[k] for r in rows])) for k in METRICS}


def fly_path(path: TimedPath, cfg: Config, seed: int = 0) -> npt.NDArray[np.float64]:
    """Positions ``(k, 3)`` [m] of one simulated drone while it follows ``path`` on its timing."""
    one = cfg.replace("swarm", n_drones=1)
    dt_s = 1.0 / one.swarm.control_rate_hz
    start = np.array([[path.points_m[0, 0], path.points_m[0, 1], 0.0]])
    sim = QuadrotorSimulator(1, one.vehicle, one.zone, start_positions_m=start, seed=seed)
    track: list[npt.NDArray[np.float64]] = []
    with sim, Fleet(sim, one) as fleet:
        fleet.take_off(float(path.points_m[0, 2]))
        fleet.run_until_idle(dt_s, timeout_s=30.0)
        fleet.follow_path(path, shape=None)
        limit = int((path.duration_s + 30.0) / dt_s)
        for _ in range(limit):
            state = fleet.step(dt_s)
            if state.phase is not FleetPhase.FOLLOWING_PATH:
                break
            if not state.approaching:
                track.append(state.positions_m[0].copy())
    return np.asarray(track, dtype=np.float64).reshape(-1, 3)


def _score_trace(trace: Trace, cfg: Config, ours: str) -> dict[str, dict[str, float]]:
    scores = {}
    for method in dict.fromkeys(("none", "paper", ours, *METHODS)):
        path = process_path(trace.t_s, trace.points_px, None, cfg, method=method)
        scores[method] = distance_stats(path.points_m, trace.true_polyline_m)
    return scores


def assisted_path(trace: Trace, cfg: Config, ours: str) -> tuple[TimedPath, str]:
    """The path flown when the shape assist's suggestion for the stroke is taken, and the kind
    recognised (``free`` when no shape is found). As in the session, a stroke with no shape, or
    whose shape changes nothing visible, is flown as drawn with ``ours``."""
    shape = fit_shape(trace.points_px, cfg)
    kind = ShapeKind.FREE.value if shape is None else shape.kind.value
    if shape is None or shape.changes_nothing:
        return process_path(trace.t_s, trace.points_px, None, cfg, method=ours), kind
    return _flown_exact_px(shape.points_px, cfg), kind


def _plane(trace: Trace, cfg: Config) -> npt.NDArray[np.float64]:
    """The stroke in the flight plane: x and z [m] by Eq. 1."""
    return np.asarray(screen_to_world(trace.points_px, None, cfg.screen, cfg.zone)[:, [0, 2]])


def _flown_exact(plane_m: npt.NDArray[np.float64], cfg: Config) -> TimedPath:
    """A shape in the flight plane ``(m, 2)`` [m] through the pipeline unsmoothed, as the session
    flies a fitted stroke."""
    world = np.column_stack([plane_m[:, 0], np.zeros(len(plane_m)), plane_m[:, 1]])
    return _flown_exact_px(world_to_screen(world, cfg.screen, cfg.zone)[0], cfg)


def _flown_exact_px(points_px: npt.NDArray[np.float64], cfg: Config) -> TimedPath:
    t_s = arc_length(points_px) / cfg.trajectory.speed_mps  # any increasing time: not smoothed
    return process_path(t_s, points_px, None, cfg, stroke_starts=[0], exact_starts=[0])


def template_path(
    trace: Trace, cfg: Config, ours: str, known: list[template_recogniser.Template]
) -> tuple[TimedPath, str]:
    """The $1-style baseline: the template's shape named for the stroke, stretched onto the
    stroke's bounding box; a stroke named ``free`` is flown with ``ours``."""
    stroke = _plane(trace, cfg)
    name, _ = template_recogniser.recognise(stroke, known)
    if name == ShapeKind.FREE.value:
        return process_path(trace.t_s, trace.points_px, None, cfg, method=ours), name
    ideal = shape_polyline(TraceShape(name), 1.0, np.zeros(3))[:, [0, 2]]
    return _flown_exact(template_recogniser.place_in_box(ideal, stroke), cfg), name


def _templates() -> list[template_recogniser.Template]:
    return template_recogniser.templates(
        {s.value: shape_polyline(s, 1.0, np.zeros(3))[:, [0, 2]] for s in TABLE_I_SHAPES}
    )


def true_shape_path(trace: Trace, cfg: Config) -> TimedPath:
    """The true shape moved, turned and scaled onto the stroke by least squares, then flown.

    The bound of any shape assist that keeps the drawn position, size and orientation: it knows
    the shape meant and fits only where the hand put it (4 parameters, in the flight plane)."""
    stroke = _plane(trace, cfg)
    stroke = stroke[np.linspace(0, len(stroke) - 1, BOUND_SAMPLES).astype(int)]
    true = trace.true_polyline_m[:, [0, 2]]
    true = true[np.unique(np.linspace(0, len(true) - 1, BOUND_SAMPLES).astype(int))]
    centre = true.mean(axis=0)

    def placed(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        c, s = np.cos(p[1]), np.sin(p[1])
        return np.asarray(p[0] * (true - centre) @ np.array([[c, s], [-s, c]]) + centre + p[2:])

    fit = least_squares(lambda p: distances_to_polyline(stroke, placed(p)), [1.0, 0.0, 0.0, 0.0])
    return _flown_exact(placed(fit.x), cfg)


def _score_assisted(
    traces: list[Trace], cfg: Config, ours: str
) -> tuple[dict[str, float], dict[str, int]]:
    """Mean error of the assisted paths and how often each kind was recognised."""
    stats: list[dict[str, float]] = []
    kinds = dict.fromkeys((k.value for k in ShapeKind), 0)
    for trace in traces:
        path, kind = assisted_path(trace, cfg, ours)
        stats.append(distance_stats(path.points_m, trace.true_polyline_m))
        kinds[kind] += 1
    return _mean_stats(stats), kinds


def _score_flight(trace: Trace, cfg: Config, method: str, seed: int) -> dict[str, float]:
    path = process_path(trace.t_s, trace.points_px, None, cfg, method=method)
    flown = resample_uniform(fly_path(path, cfg, seed), FLIGHT_SPACING_M)
    return distance_stats(flown, trace.true_polyline_m)


def run_shape(
    shape: TraceShape,
    cfg: Config,
    seed: int,
    trials: int,
    fly: int,
    ours: str,
    model: HandModel | None = None,
) -> dict[str, Any]:
    """Scores of one shape, averaged over ``trials`` attempts (``fly`` of them flown)."""
    rng = np.random.default_rng([seed, list(TraceShape).index(shape)])
    traces = [simulate_trace(shape, cfg, rng, model) for _ in range(trials)]
    per_trace = [_score_trace(tr, cfg, ours) for tr in traces]
    methods = {m: _mean_stats([s[m] for s in per_trace]) for m in per_trace[0]}
    assisted, recognised = _score_assisted(traces, cfg, ours)
    on_grid, _ = _score_assisted(traces, cfg.replace("trajectory", snap_grid_m=GRID_M), ours)
    bound = _mean_stats(
        [distance_stats(true_shape_path(tr, cfg).points_m, tr.true_polyline_m) for tr in traces]
    )
    known = _templates()
    by_template = [template_path(tr, cfg, ours, known) for tr in traces]
    template_named = dict.fromkeys(("free", *(s.value for s in TABLE_I_SHAPES)), 0)
    for _, name in by_template:
        template_named[name] += 1
    flown = (
        {
            who: _mean_stats(
                [_score_flight(tr, cfg, m, seed + i) for i, tr in enumerate(traces[:fly])]
            )
            for who, m in (("paper", "paper"), ("ours", ours))
        }
        if fly > 0
        else {}
    )
    return {
        "raw": methods["none"],
        "paper": methods["paper"],
        "ours": methods[ours],
        "assisted": assisted,
        "assisted_grid": on_grid,
        "true_shape_fit": bound,
        "template": _mean_stats(
            [
                distance_stats(p.points_m, tr.true_polyline_m)
                for (p, _), tr in zip(by_template, traces, strict=True)
            ]
        ),
        "template_named": template_named,
        "recognised": recognised,
        "methods": methods,
        "flown": flown,
        "ratio_ours_paper": {k: methods[ours][k] / methods["paper"][k] for k in METRICS},
        "samples_per_trace": float(np.mean([len(tr.t_s) for tr in traces])),
    }


def off_grid(cfg: Config, seed: int, trials: int, ours: str, model: HandModel) -> dict[str, Any]:
    """Mean assisted error [m] without and with the grid on Table I's patterns drawn off the grid
    (:data:`OFF_GRID_SIZE_M`), per shape: what the grid costs where the drawing is not on it."""
    placed = dataclasses.replace(model, size_m=OFF_GRID_SIZE_M, center_m=OFF_GRID_CENTER_M)
    gridded = cfg.replace("trajectory", snap_grid_m=GRID_M)
    out = {}
    for shape in TABLE_I_SHAPES:
        rng = np.random.default_rng([seed, list(TraceShape).index(shape), 1])
        traces = [simulate_trace(shape, cfg, rng, placed) for _ in range(trials)]
        out[shape.value] = {
            "assisted_m": _score_assisted(traces, cfg, ours)[0]["mean_m"],
            "assisted_grid_m": _score_assisted(traces, gridded, ours)[0]["mean_m"],
        }
    return out


def longest_trace(cfg: Config, seed: int, model: HandModel) -> Trace:
    """The first :data:`MAX_PATH_POINTS` samples of ``model`` tracing the square over and over."""
    frames_s = 1.2 * MAX_PATH_POINTS / model.fps_hz  # spare frames for the dropped ones
    long_model = dataclasses.replace(model, draw_time_s=(frames_s, frames_s, frames_s))
    trace = simulate_trace(TraceShape.SQUARE, cfg, np.random.default_rng(seed), long_model)
    n = MAX_PATH_POINTS
    return dataclasses.replace(trace, t_s=trace.t_s[:n], points_px=trace.points_px[:n])


def processing_ms(cfg: Config, trace: Trace) -> dict[str, float]:
    """Wall time [ms] of :func:`process_path` on ``trace`` per smoother, best of the repeats."""
    best = {}
    for method in METHODS:
        times = []
        for _ in range(TIMING_REPEATS):
            start = time.perf_counter()
            process_path(trace.t_s, trace.points_px, None, cfg, method=method)
            times.append(time.perf_counter() - start)
        best[method] = 1e3 * min(times)
    return best


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the benchmark with the default configuration; the figures measured in this run."""
    cfg = Config()
    trials, fly = max(1, int(args.trials)), max(0, min(int(args.fly), int(args.trials)))
    model = INPUT_MODELS[getattr(args, "input", "hand")]
    start = time.perf_counter()
    shapes = {
        shape.value: run_shape(shape, cfg, int(args.seed), trials, fly, args.method, model)
        for shape in TraceShape
    }
    return {
        "ours_method": args.method,
        "seed": int(args.seed),
        "trials": trials,
        "flown_trials": fly,
        "input": getattr(args, "input", "hand"),
        "hand_model": dict(vars(model)),
        "shapes": shapes,
        "ours_beats_paper_mean_everywhere": all(
            s["ours"]["mean_m"] < s["paper"]["mean_m"] for s in shapes.values()
        ),
        "ours_beats_paper_mean_and_max_everywhere": all(
            s["ours"][k] < s["paper"][k] for s in shapes.values() for k in ("mean_m", "max_m")
        ),
        "confusion": {name: s["recognised"] for name, s in shapes.items()},
        "assist_goal_m": ASSIST_GOAL_M,
        "assisted_meets_goal": {
            row: {
                shape.value: shapes[shape.value][row]["mean_m"] <= ASSIST_GOAL_M
                for shape in TABLE_I_SHAPES
            }
            for row in ("assisted", "assisted_grid")
        },
        "grid_m": GRID_M,
        "off_grid": off_grid(cfg, int(args.seed), trials, args.method, model),
        "free_assisted_vs_best_smoother": _free_vs_best(shapes[TraceShape.FREE.value]),
        "processing_samples": MAX_PATH_POINTS,
        "processing_ms": processing_ms(cfg, longest_trace(cfg, int(args.seed), model)),
        "wall_s": time.perf_counter() - start,
    }


def _free_vs_best(free: dict[str, Any]) -> dict[str, Any]:
    """The assisted mean error on free curves against the best smoother's (ratio <= 1: no worse)."""
    best = min(free["methods"], key=lambda m: free["methods"][m]["mean_m"])
    best_m = free["methods"][best]["mean_m"]
    return {
        "best_smoother": best,
        "best_mean_m": best_m,
        "assisted_mean_m": free["assisted"]["mean_m"],
        "ratio": free["assisted"]["mean_m"] / best_m,
    }


def _cm(stats: dict[str, float] | None, key: str) -> str:
    return f"{100 * stats[key]:5.1f}" if stats else "    -"


def format_text(result: dict[str, Any]) -> str:
    """A readable Table I: errors in cm per shape, raw / paper / ours / flown, and ratios."""
    shapes = result["shapes"]
    ours = result["ours_method"]
    head = "".join(f"{name:>28}" for name in shapes)
    sub = "".join(f"{'max  mean  rmse':>28}" for _ in shapes)
    lines = [
        f"Tracing error vs the true 1 m shape [cm], {result['input']} input, "
        f"mean of {result['trials']} attempts "
        f"(seed {result['seed']}); ours = {ours}",
        f"{'':22}{head}",
        f"{'':22}{sub}",
    ]
    rows = [
        ("raw (resampled only)", "raw"),
        ("paper (alpha-beta 0.7)", "paper"),
        (f"ours ({ours})", "ours"),
        ("assisted (shape fit)", "assisted"),
        (f"assisted, {result['grid_m']:g} m grid", "assisted_grid"),
        ("bound: true shape fit", "true_shape_fit"),
        ("$1 template + box", "template"),
    ]
    for label, key in rows:
        lines.append(
            f"{label:22}"
            + "".join(
                f"{'':11}" + " ".join(_cm(s[key], k) for k in METRICS) for s in shapes.values()
            )
        )
    for who in ("paper", "ours"):
        label = f"flown, {who}"
        lines.append(
            f"{label:22}"
            + "".join(
                f"{'':11}" + " ".join(_cm(s["flown"].get(who), k) for k in METRICS)
                for s in shapes.values()
            )
        )
    lines.append(
        f"{'ratio ours/paper':22}"
        + "".join(
            f"{'':11}" + " ".join(f"{s['ratio_ours_paper'][k]:5.2f}" for k in METRICS)
            for s in shapes.values()
        )
    )
    lines += ["", "every smoother (drawn path, cm):"]
    for method in next(iter(shapes.values()))["methods"]:
        lines.append(
            f"  {method:20}"
            + "".join(
                f"{'':11}" + " ".join(_cm(s["methods"][method], k) for k in METRICS)
                for s in shapes.values()
            )
        )
    lines.append(
        f"\nours beats the paper's mean error on every shape: "
        f"{result['ours_beats_paper_mean_everywhere']}; mean and max: "
        f"{result['ours_beats_paper_mean_and_max_everywhere']}  ({result['wall_s']:.1f} s)"
    )
    lines += ["", *_confusion_lines(result)]
    lines.append(
        f"processing {result['processing_samples']} samples [ms, best of {TIMING_REPEATS}]: "
        + ", ".join(f"{m} {ms:.1f}" for m, ms in result["processing_ms"].items())
    )
    return "\n".join(lines)


def _confusion_lines(result: dict[str, Any]) -> list[str]:
    """The confusion table (attempts per true shape and recognised kind) and the goals."""
    kinds = [k.value for k in ShapeKind]
    lines = [
        f"shape assist: recognised kind per true shape ({result['trials']} attempts each)",
        f"  {'true / recognised':20}" + "".join(f"{k:>9}" for k in kinds),
    ]
    for name, counts in result["confusion"].items():
        lines.append(f"  {name:20}" + "".join(f"{counts[k]:9d}" for k in kinds))
    names = list(next(iter(result["shapes"].values()))["template_named"])
    lines += [
        f"$1 template recogniser (score >= {template_recogniser.ACCEPT_SCORE}), named:",
        f"  {'true / named':20}" + "".join(f"{k:>9}" for k in names),
    ]
    for name, s in result["shapes"].items():
        lines.append(f"  {name:20}" + "".join(f"{s['template_named'][k]:9d}" for k in names))
    goal = result["assisted_meets_goal"]
    free = result["free_assisted_vs_best_smoother"]
    off = result["off_grid"]
    lines += [
        f"assisted mean error <= {100 * result['assist_goal_m']:.1f} cm (the paper's mouse): "
        + ", ".join(f"{name} {ok}" for name, ok in goal["assisted"].items())
        + f"; with the {result['grid_m']:g} m grid: "
        + ", ".join(f"{name} {ok}" for name, ok in goal["assisted_grid"].items()),
        f"off the grid ({OFF_GRID_SIZE_M:g} m patterns, box edges 12.5 cm from its lines), "
        "assisted mean without / with the grid [cm]: "
        + ", ".join(
            f"{name} {100 * o['assisted_m']:.2f} / {100 * o['assisted_grid_m']:.2f}"
            for name, o in off.items()
        ),
        f"free curves: assisted {100 * free['assisted_mean_m']:.2f} cm vs the best smoother "
        f"({free['best_smoother']}) {100 * free['best_mean_m']:.2f} cm, ratio {free['ratio']:.3f}",
    ]
    return lines
