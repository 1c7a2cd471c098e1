"""The figures of a user study's report (paper IV, Fig. 7-10), as PNG and SVG.

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no display), from the kept
trials of a :class:`~swarmpaint.study.stats.StudyData`:

* ``tracing_paths``: per tracing item, every kept trial's flown path (the processed path where
  nothing flew) over the ground truth, seen in the pattern's plane: ground truth blue, hand red
  dashed, mouse green dashed, as the paper's Fig. 7 (shape assist: dotted / dash-dot);
* ``targeting_ITEM``: top views of targeting trials (Fig. 8-9): targets as stars, each drone's
  final position in its target's colour (matched by the optimal assignment), the swarm
  centroid's track in grey;
* ``errors_tracing`` / ``errors_targeting``: box plots of the errors and times per item and
  condition;
* ``likert``: the answers to every questionnaire item per condition as diverging stacked bars
  (Fig. 10), centred on the scale's middle.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from swarmpaint.files import atomic_write, check_output_dir
from swarmpaint.study.stats import TLX_SUBSCALES, StudyData, TrialRecord

Array = npt.NDArray[np.float64]

INPUT_COLOURS = {"hand": "tab:red", "mouse": "tab:green"}
"""Trace colours by input, as the paper's Fig. 7."""
GROUND_TRUTH_COLOUR = "tab:blue"
ASSIST_STYLES = {"off": "--", "suggest": ":", "automatic": "-."}
CLOSED_PATTERNS = {"square", "circle", "triangle"}
AXIS_NAMES = ("x", "y", "z")
MAX_TARGETING_PANELS = 6
"""Targeting trials drawn per item (the first ones by participant and repetition)."""
LIKERT_LEVELS = 7
CAPTIONS = {
    "tracing_paths": "Traced paths over the ground truth (blue): hand red, mouse green",
    "errors_tracing": "Tracing: mean error and time per item and condition (kept trials)",
    "errors_targeting": "Targeting: formation and per-drone errors and time per pattern",
    "likert": "Questionnaire answers per item and condition (diverging around the middle)",
}


def caption(stem: str) -> str:
    """The caption of the figure saved as ``stem``."""
    if stem.startswith("targeting_"):
        return f"Top view of the targeting trials, pattern {stem.removeprefix('targeting_')}"
    return CAPTIONS.get(stem, stem)


def write_figures(study: StudyData, out_dir: Path) -> list[Path]:
    """Draw every figure the study has data for into ``out_dir``; returns the PNG and SVG paths."""
    figures: list[tuple[str, Figure | None]] = [("tracing_paths", plot_tracing_paths(study))]
    figures += [(f"targeting_{i}", plot_targeting(study, i)) for i in study.items("targeting")]
    figures += [
        ("errors_tracing", plot_tracing_errors(study)),
        ("errors_targeting", plot_targeting_errors(study)),
        ("likert", plot_likert(study)),
    ]
    drawn = [(stem, fig) for stem, fig in figures if fig is not None]
    if not drawn:
        return []
    out = check_output_dir(out_dir, "figure folder")
    return [path for stem, fig in drawn for path in _save(fig, out / stem)]


def _save(fig: Figure, stem: Path) -> list[Path]:
    FigureCanvasAgg(fig)
    paths = []
    for fmt in ("png", "svg"):
        path = stem.with_suffix(f".{fmt}")
        with atomic_write(path, "wb", "figure") as fh:
            fig.savefig(fh, format=fmt, metadata={"Date": None} if fmt == "svg" else None)
        paths.append(path)
    return paths


def _path_of(study: StudyData, trial: TrialRecord) -> Array | None:
    """The flown path of a trial, or its processed path where it did not fly."""
    for kind in ("flown", "processed"):
        points = study.streams.get((trial.id, kind))
        if points is not None and len(points) >= 2:
            return points[:, 1:4]
    return None


def _plane(ground_truth: Array) -> tuple[int, int]:
    """The two world axes along which the ground truth spreads most, in axis order."""
    spread = np.ptp(ground_truth, axis=0)
    first, second = sorted(int(i) for i in np.argsort(spread)[-2:])
    return first, second


def plot_tracing_paths(study: StudyData) -> Figure | None:
    """Fig. 7: per item, the kept trials' paths over the ground truth."""
    items = study.items("tracing")
    if not items:
        return None
    cols = min(len(items), 3)
    rows = -(-len(items) // cols)
    fig = Figure(figsize=(4.6 * cols, 4.6 * rows), dpi=100, layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, item in zip(axes, items, strict=False):
        _draw_item_paths(ax, study, item)
    for ax in axes[len(items) :]:
        ax.set_axis_off()
    fig.legend(handles=_path_legend(study), loc="outside lower center", ncols=4)
    return fig


def _draw_item_paths(ax: Axes, study: StudyData, item: str) -> None:
    trials = [t for t in study.trials if t.task == "tracing" and t.item == item]
    truth = next(
        (
            study.streams[(t.id, "ground_truth")]
            for t in trials
            if (t.id, "ground_truth") in study.streams
        ),
        None,
    )
    paths = [(t, p) for t in trials if (p := _path_of(study, t)) is not None]
    reference = truth[:, 1:4] if truth is not None else (paths[0][1] if paths else None)
    ax.set_title(f"{item} ({len(trials)} kept trials)")
    if reference is None:
        ax.text(0.5, 0.5, "no stored paths", ha="center", va="center", transform=ax.transAxes)
        return
    a, b = _plane(reference)
    for trial, path in paths:
        cond = study.condition(trial.condition)
        ax.plot(
            path[:, a], path[:, b], ASSIST_STYLES.get(cond.shape_assist, "--"),
            color=INPUT_COLOURS.get(cond.input, "tab:purple"), lw=1.0, alpha=0.6,
        )  # fmt: skip
    if truth is not None:
        gt = truth[:, 1:4]
        if item in CLOSED_PATTERNS:
            gt = np.vstack([gt, gt[:1]])
        ax.plot(gt[:, a], gt[:, b], "-", color=GROUND_TRUTH_COLOUR, lw=2.0, zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"{AXIS_NAMES[a]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[b]} [m]")
    ax.grid(alpha=0.3)


def _path_legend(study: StudyData) -> list[Line2D]:
    handles = [Line2D([], [], color=GROUND_TRUTH_COLOUR, lw=2.0, label="ground truth")]
    for cid in study.task_conditions("tracing"):
        cond = study.condition(cid)
        handles.append(Line2D(
            [], [], ls=ASSIST_STYLES.get(cond.shape_assist, "--"),
            color=INPUT_COLOURS.get(cond.input, "tab:purple"), label=cid,
        ))  # fmt: skip
    return handles


def plot_targeting(study: StudyData, item: str) -> Figure | None:
    """Fig. 8-9: top views of the first targeting trials of ``item``."""
    trials = [
        t for t in study.trials
        if t.task == "targeting" and t.item == item and (t.id, "targets") in study.streams
    ][:MAX_TARGETING_PANELS]  # fmt: skip
    if not trials:
        return None
    cols = min(len(trials), 3)
    rows = -(-len(trials) // cols)
    fig = Figure(figsize=(3.6 * cols, 3.6 * rows + 0.6), dpi=100, layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, trial in zip(axes, trials, strict=False):
        _draw_top_view(ax, study, trial)
    for ax in axes[len(trials) :]:
        ax.set_axis_off()
    fig.suptitle(f"Targeting, pattern {item}: top views")
    fig.legend(
        handles=[
            Line2D([], [], ls="", marker="*", ms=12, color="0.3", label="target"),
            Line2D([], [], ls="", marker="o", ms=7, color="0.3", label="drone, final position"),
            Line2D([], [], color="0.55", lw=1.5, label="centroid track"),
            Line2D([], [], ls="", marker="+", ms=10, color="0.3", label="targets' centroid"),
        ],
        loc="outside lower center", ncols=4,
    )  # fmt: skip
    return fig


def _draw_top_view(ax: Axes, study: StudyData, trial: TrialRecord) -> None:
    targets = study.streams[(trial.id, "targets")][:, 1:3]
    colours = colormaps["tab10"](np.arange(len(targets)) % 10)
    track = study.streams.get((trial.id, "centroid_track"))
    if track is not None and len(track):
        ax.plot(track[:, 1], track[:, 2], "-", color="0.55", lw=1.5, zorder=1)
    final = study.streams.get((trial.id, "final"))
    if final is not None and len(final):
        drones = final[:, 1:3]
        rows, cols = linear_sum_assignment(cdist(drones, targets))
        for r, c in zip(rows, cols, strict=True):
            ax.plot(*drones[r], "o", color=colours[c], ms=7, zorder=3)
            ax.plot(*zip(drones[r], targets[c], strict=True), ":", color=colours[c], lw=1.0)
    ax.scatter(targets[:, 0], targets[:, 1], marker="*", s=180, c=colours, edgecolors="k",
               linewidths=0.5, zorder=4)  # fmt: skip
    ax.plot(*targets.mean(axis=0), "+", color="0.3", ms=10, zorder=4)
    error = "" if trial.mean_error_m is None else f", {trial.mean_error_m * 100:.1f} cm"
    ax.set_title(f"{trial.participant} #{trial.repetition}{error}", fontsize=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)


def _boxes(
    ax: Axes, groups: Sequence[str], series: Sequence[tuple[str, str, Sequence[Sequence[float]]]],
    ylabel: str,
) -> None:  # fmt: skip
    """Box plots side by side: for each group (x position), one box per series."""
    width = 0.8 / max(len(series), 1)
    for k, (label, colour, data) in enumerate(series):
        positions = np.arange(len(groups)) + (k - (len(series) - 1) / 2) * width
        present = [(p, d) for p, d in zip(positions, data, strict=True) if len(d)]
        if not present:
            continue
        parts = ax.boxplot(
            [list(d) for _, d in present], positions=[p for p, _ in present],
            widths=width * 0.85, patch_artist=True, manage_ticks=False,
            medianprops={"color": "black"},
        )  # fmt: skip
        for box in parts["boxes"]:
            box.set(facecolor=colour, alpha=0.55)
        ax.plot([], [], "s", color=colour, alpha=0.55, label=label)
    ax.set_xticks(np.arange(len(groups)), list(groups))
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def _condition_colour(study: StudyData, cid: str, k: int) -> str:
    cond = study.condition(cid)
    if cond.shape_assist == "off" and cond.input in INPUT_COLOURS:
        return INPUT_COLOURS[cond.input]
    return f"C{(k + 2) % 10}"


def _metric(trials: Sequence[TrialRecord], metric: str, scale: float = 1.0) -> list[float]:
    return [v * scale for t in trials if (v := t.metric(metric)) is not None]


def plot_tracing_errors(study: StudyData) -> Figure | None:
    """Box plots of the tracing mean error [cm] and time [s] per item and condition."""
    items = study.items("tracing")
    if not items:
        return None
    fig = Figure(figsize=(11.0, 4.4), dpi=100, layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric, scale, label in (
        (axes[0], "mean_error_m", 100.0, "mean error [cm]"),
        (axes[1], "time_s", 1.0, "time [s]"),
    ):
        series = []
        for k, cid in enumerate(study.task_conditions("tracing")):
            mine = [t for t in study.trials if t.task == "tracing" and t.condition == cid]
            data = [_metric([t for t in mine if t.item == i], metric, scale) for i in items]
            series.append((cid, _condition_colour(study, cid, k), data))
        _boxes(ax, items, series, label)
    if axes[0].get_legend_handles_labels()[1]:  # no box when no kept trial has a path
        axes[0].legend()
    fig.suptitle("Tracing: kept trials per item and condition")
    return fig


def plot_targeting_errors(study: StudyData) -> Figure | None:
    """Box plots of the targeting errors [cm] (formation, each drone) and time [s] per pattern."""
    items = study.items("targeting")
    if not items:
        return None
    trials = [t for t in study.trials if t.task == "targeting"]
    fig = Figure(figsize=(14.0, 4.4), dpi=100, layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, metric, scale, label in (
        (axes[0], "mean_error_m", 100.0, "formation mean error [cm]"),
        (axes[2], "time_s", 1.0, "time [s]"),
    ):
        series = []
        for k, cid in enumerate(study.task_conditions("targeting")):
            mine = [t for t in trials if t.condition == cid]
            data = [_metric([t for t in mine if t.item == i], metric, scale) for i in items]
            series.append((cid, _condition_colour(study, cid, k), data))
        _boxes(ax, items, series, label)
    drone_series = [
        (f"drone {d + 1}", f"C{d % 10}",
         [_metric([t for t in trials if t.item == i], f"drone_{d}_error_m", 100.0) for i in items])
        for d in study.drones()
    ]  # fmt: skip
    _boxes(axes[1], items, drone_series, "drone error [cm]")
    for ax in axes:
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=8)
    fig.suptitle("Targeting: kept trials per pattern")
    return fig


def _likert_rows(study: StudyData) -> list[tuple[str, str, str, list[float]]]:
    """(questionnaire, item, condition, answers) for every rated item and condition."""
    rated = [
        a for a in study.answers if a.questionnaire in ("tlx", "likert") and a.value is not None
    ]
    items = [("tlx", s) for s in TLX_SUBSCALES if any(a.item == s for a in rated)]
    items += list(
        dict.fromkeys((a.questionnaire, a.item) for a in rated if a.questionnaire == "likert")
    )
    conditions = [c.id for c in study.conditions if any(a.condition == c.id for a in rated)]
    conditions += sorted({a.condition for a in rated} - set(conditions))
    rows = []
    for q, item in items:
        for c in conditions:
            values = [
                float(a.value)
                for a in rated
                if (a.questionnaire, a.item, a.condition) == (q, item, c) and a.value is not None
            ]
            if values:
                rows.append((q, item, c, values))
    return rows


def _levels(questionnaire: str, values: Sequence[float], scale: str) -> Array:
    """Answers as levels 1..7 (the NASA 0..100 scale in 7 equal bands)."""
    v = np.asarray(values, dtype=np.float64)
    if questionnaire == "tlx" and scale == "nasa":
        v = np.minimum(np.floor(v / (100.0 / LIKERT_LEVELS)), LIKERT_LEVELS - 1) + 1
    return np.clip(np.rint(v), 1, LIKERT_LEVELS)


def plot_likert(study: StudyData) -> Figure | None:
    """Fig. 10: for every item and condition, the share of each answer, centred on the middle."""
    rows = _likert_rows(study)
    if not rows:
        return None
    colours = colormaps["RdYlBu_r"](np.linspace(0.05, 0.95, LIKERT_LEVELS))
    fig = Figure(figsize=(10.0, 1.2 + 0.32 * len(rows)), dpi=100, layout="constrained")
    ax = fig.subplots()
    middle = (LIKERT_LEVELS + 1) / 2
    for y, (q, _item, _c, values) in enumerate(rows):
        levels = _levels(q, values, study.scale)
        shares = np.array([np.mean(levels == k) * 100.0 for k in range(1, LIKERT_LEVELS + 1)])
        left = -shares[: int(middle) - 1].sum() - shares[int(middle) - 1] / 2
        for k, share in enumerate(shares):
            ax.barh(y, share, left=left, color=colours[k], edgecolor="white", height=0.8)
            left += share
    for y in range(1, len(rows)):
        if rows[y][:2] != rows[y - 1][:2]:
            ax.axhline(y - 0.5, color="0.6", lw=0.6)
    ax.set_yticks(np.arange(len(rows)), [f"{item.capitalize()} · {c}" for _, item, c, _ in rows])
    ax.invert_yaxis()
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlim(-100, 100)
    ax.set_xlabel("share of answers [%] (left of 0: the low end, e.g. low demand, intuitive)")
    scale = "NASA 0..100 in 7 bands" if study.scale == "nasa" else "7-point Likert"
    ax.set_title(f"Questionnaire answers ({scale}; 1 = low / perfect / intuitive)")
    fig.legend(
        handles=[Patch(color=colours[k], label=str(k + 1)) for k in range(LIKERT_LEVELS)],
        loc="outside right upper", title="answer",
    )  # fmt: skip
    ax.grid(axis="x", alpha=0.3)
    return fig
