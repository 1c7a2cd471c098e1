"""PNG plots of a recorded mission: top view of the flown paths, separation and tracking error.

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no display needed), from a
:class:`~swarmpaint.experiments.report.MissionRecord`. Time plots shade the fleet phases.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from swarmpaint.experiments.report import MissionRecord
from swarmpaint.files import atomic_write
from swarmpaint.swarm.safety import geofence_bounds

PHASE_COLOURS = {
    "landed": "#ffffff",
    "taking_off": "#e3f2fd",
    "hovering": "#f1f8e9",
    "following_path": "#fff8e1",
    "formation": "#f3e5f5",
    "landing": "#e0f7fa",
    "emergency": "#ffebee",
}


def write_plots(
    record: MissionRecord, out_dir: str | Path, r0_m: float | None = None
) -> list[Path]:
    """Write ``top_view.png``, ``separation.png`` and ``tracking_error.png``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        _save(plot_top_view(record), out / "top_view.png"),
        _save(plot_separation(record, r0_m), out / "separation.png"),
        _save(plot_tracking_error(record), out / "tracking_error.png"),
    ]


def plot_top_view(record: MissionRecord) -> Figure:
    """Seen from above: the path phase (flown vs commanded) and the whole mission, with the geofence."""
    fig = Figure(figsize=(13.0, 7.2), dpi=100, layout="constrained")
    path_ax, whole_ax = fig.subplots(1, 2)
    colours = _drone_colours(record.n_drones)
    _draw_path_phase(path_ax, record, colours)
    _draw_whole_mission(whole_ax, record, colours)
    entries: dict[str, Any] = {}
    for ax in (path_ax, whole_ax):
        ax.set_aspect("equal")
        ax.set_xlabel("x [m] (right)")
        ax.set_ylabel("y [m] (depth, away from the operator)")
        ax.grid(alpha=0.3)
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    # One legend for both axes, outside them: the layout makes room for it (a legend hung under
    # an axes of equal aspect was cut off at the figure's edge).
    fig.legend(
        list(entries.values()), list(entries), loc="outside lower center", ncol=len(entries),
        fontsize=8, frameon=False,
    )  # fmt: skip
    fig.suptitle(f"Top view, {record.n_drones} drones (one colour per drone)")
    return fig


def _draw_path_phase(ax: Axes, record: MissionRecord, colours: npt.NDArray[np.float64]) -> None:
    rows = record.tracking
    if not rows.any():
        ax.set_title("Path following: no path was flown")
        return
    flown = record.positions_m[rows][:, :, :2]
    goals = record.goals_m[rows][:, :, :2]
    ax.add_collection(LineCollection(list(goals.transpose(1, 0, 2)), colors="k", lw=0.9, ls="--"))
    ax.plot([], [], color="k", lw=0.9, ls="--", label="commanded (each drone's slot)")
    ax.add_collection(
        LineCollection(list(flown.transpose(1, 0, 2)), colors=colours, lw=1.6, alpha=0.85)
    )
    ax.plot([], [], color="C0", lw=1.6, label="flown")
    centre = goals.mean(axis=1)
    ax.plot(
        centre[:, 0], centre[:, 1], color="0.35", lw=2.5, alpha=0.6, label="formation centre path"
    )
    ax.autoscale()
    error = record.tracking_error_m[rows]
    ax.set_title(f"Path following: mean error {np.mean(error):.3f} m, max {np.max(error):.3f} m")


def _draw_whole_mission(ax: Axes, record: MissionRecord, colours: npt.NDArray[np.float64]) -> None:
    lo, hi = geofence_bounds(record.zone)
    ax.add_patch(Rectangle(tuple(lo[:2]), *(hi[:2] - lo[:2]), fill=False, ec="C3", ls="--", lw=1.0))
    ax.plot([], [], color="C3", ls="--", lw=1.0, label="geofence")
    xy = record.positions_m[:, :, :2]
    ax.add_collection(
        LineCollection(list(xy.transpose(1, 0, 2)), colors=colours, lw=0.9, alpha=0.7)
    )
    ax.plot([], [], color="C0", lw=0.9, label="flown")
    formation = np.flatnonzero(np.array(record.phase) == "formation")
    if formation.size:
        slots = record.goals_m[formation[-1]]
        ax.scatter(
            slots[:, 0],
            slots[:, 1],
            s=70,
            marker="s",
            facecolors="none",
            ec="k",
            lw=0.8,
            label="final formation slots",
            zorder=3,
        )
    ax.scatter(
        xy[0, :, 0],
        xy[0, :, 1],
        s=22,
        marker="o",
        c=colours,
        ec="k",
        lw=0.5,
        zorder=4,
        label="start (floor)",
    )
    ax.scatter(
        xy[-1, :, 0], xy[-1, :, 1], s=30, marker="x", c=colours, lw=1.3, zorder=4, label="touchdown"
    )
    pad = 0.15
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_title("Whole mission: take off, path, formation change, landing")


def plot_separation(record: MissionRecord, r0_m: float | None = None) -> Figure:
    """Smallest distance between any two drones over time, with the safety distance."""
    fig = Figure(figsize=(8.0, 3.8), dpi=110)
    ax = fig.add_subplot()
    _shade_phases(ax, record)
    sep = np.where(np.isfinite(record.min_separation_m), record.min_separation_m, np.nan)
    ax.plot(record.time_s, sep, color="C0", lw=1.5, label="minimum separation")
    ax.axhline(record.safety_distance_m, color="C3", lw=1.2, ls="--", label="safety distance")
    if r0_m is not None:
        ax.axhline(r0_m, color="0.5", lw=1.0, ls=":", label="repulsion range r0")
    finite = sep[np.isfinite(sep)]
    top = max(float(finite.max()) if finite.size else 1.0, record.safety_distance_m) * 1.15
    ax.set_ylim(0.0, top)
    _time_axis(ax, record)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance [m]")
    worst = float(np.nanmin(sep)) if finite.size else float("nan")
    ax.set_title(f"Closest pair of drones (minimum {worst:.3f} m)")
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


def _time_axis(ax: Axes, record: MissionRecord) -> None:
    """The run's time span on the x axis; a second wide for a run stopped in its first tick."""
    start_s, end_s = float(record.time_s[0]), float(record.time_s[-1])
    ax.set_xlim(start_s, end_s if end_s > start_s else start_s + 1.0)


def plot_tracking_error(record: MissionRecord) -> Figure:
    """Distance of the drones from their commanded slots while a path is flown: mean and max."""
    fig = Figure(figsize=(8.0, 3.8), dpi=110)
    ax = fig.add_subplot()
    _shade_phases(ax, record)
    error = record.tracking_error_m
    rows = record.tracking
    t = np.where(rows, record.time_s, np.nan)
    if rows.any():
        mean = np.where(rows, np.nanmean(np.where(rows[:, None], error, 0.0), axis=1), np.nan)
        worst = np.where(rows, np.nanmax(np.where(rows[:, None], error, 0.0), axis=1), np.nan)
        ax.fill_between(t, 0.0, worst, color="C1", alpha=0.25, label="max over drones")
        ax.plot(t, worst, color="C1", lw=1.0)
        ax.plot(t, mean, color="C0", lw=1.5, label="mean over drones")
        ax.set_title(
            f"Tracking error while following the path (mean {np.nanmean(error):.3f} m, "
            f"max {np.nanmax(error):.3f} m)"
        )
    else:
        ax.set_title("Tracking error: no path was followed")
    _time_axis(ax, record)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to commanded slot [m]")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


def _shade_phases(ax: Axes, record: MissionRecord) -> None:
    phases = np.array(record.phase)
    change = np.flatnonzero(phases[1:] != phases[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [phases.size - 1]])
    seen: set[str] = set()
    for a, b in zip(starts, ends, strict=True):
        name = str(phases[a])
        label = name.replace("_", " ") if name not in seen else None
        seen.add(name)
        ax.axvspan(
            record.time_s[a],
            record.time_s[b],
            color=PHASE_COLOURS.get(name, "#eeeeee"),
            label=label,
            zorder=0,
        )


def _drone_colours(n: int) -> npt.NDArray[np.float64]:
    colours: npt.NDArray[np.float64] = colormaps["turbo"](np.linspace(0.05, 0.95, n))
    return colours


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    with atomic_write(path, "wb", "plot") as fh:
        fig.savefig(fh, format="png")
    return path
