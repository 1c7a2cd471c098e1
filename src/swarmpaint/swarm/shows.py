"""Keyframed show files: formations with times, validated before flight (issue 12).

A show file (TOML, ``docs/show-files.md``) is a list of keyframes, each a time, a hold and a
formation: a built-in shape (:mod:`swarmpaint.swarm.formations`), a contour given inline or read
from an SVG file, filled or spread along (:mod:`swarmpaint.swarm.contours`), or explicit points
(inline or a CSV file). Formations are offsets from the show origin, ``(0, 0, height_m)`` in the
world frame; hand control moves, turns and scales the whole show about it
(:mod:`swarmpaint.swarm.show_fleet`).

:func:`plan_show` lays every keyframe out for ``n`` drones and assigns them from one keyframe to
the next with :func:`~swarmpaint.swarm.assignment.assign_slots` (least total squared travel).
Between keyframes every drone flies a straight line with one shared minimum-jerk profile, from
the end of the hold to the next keyframe's time. :func:`check_show` validates the plan as a show
validator does, keyframe by keyframe:

* spacing: every two slots of a keyframe at least ``swarm.safety_distance_m +
  swarm.safety_margin_m`` apart;
* transitions: the same distance along the straight lines into the keyframe, computed exactly
  (:func:`~swarmpaint.swarm.assignment.synchronized_clearance_m`: the closest approach of every
  pair that can come near, not a sampling in time);
* speed and acceleration: the profile peaks at ``1.875 L / T`` and ``5.774 L / T^2`` for the
  longest line ``L`` and the transition time ``T``; both must stay within the fleet's
  TRANSITION_SPEED_SHARE of ``swarm.max_speed_mps`` and ``swarm.max_accel_mps2``, which leaves
  the controller room to correct tracking errors;
* geofence: every slot inside the goal box (the box is convex, so the straight lines between
  slots inside it stay inside).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.files import read_text
from swarmpaint.swarm.assignment import (
    UNTANGLE_WITHIN_M,
    assign_slots,
    capt_separation_m,
    synchronized_clearance_m,
    untangle,
)
from swarmpaint.swarm.contours import (
    Contour,
    best_turn,
    contour_slots,
    how_many_fit,
    make_contour,
)
from swarmpaint.swarm.fleet import (
    MIN_JERK_PEAK_ACCEL,
    MIN_JERK_PEAK_SPEED,
    TRANSITION_SPEED_SHARE,
)
from swarmpaint.swarm.formation_files import (
    extent_m,
    read_image_contours,
    read_points_csv,
    read_svg_contours,
    scale_contours,
)
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.swarm.safety import goal_bounds, min_separation_m

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

SOURCES = ("shape", "contour", "svg", "image", "csv", "points")
"""The keys of which a keyframe names exactly one: where its formation comes from."""
KEYFRAME_KEYS = frozenset(
    {*SOURCES, "name", "time_s", "hold_s", "closed", "fill", "spacing_m", "size_m"}
    | {"rotation_deg", "center_m", "all_paths"}
)
SHOW_KEYS = frozenset({"name", "height_m", "zone_m", "spacing_m", "fill", "keyframe"})
SIZE_GROWTH = 1.02
"""Step [x] by which an auto-sized outline grows until its drones are far enough apart."""
MAX_SIZE_GROWTH = 20.0
"""An auto-sized figure is refused once it would be this many times the size its length (or, filled,
its drone count) alone needs: outlines on top of each other or a hair-thin figure never hold the
drones, or only hundreds of metres across."""
MIN_REFUSED_SIZE_M = 20.0
"""... and larger than this [m]: a few drones on a figure of many turns (a spiral) need it a few
metres across, many times what their count alone needs, and fewer drones never need more."""
MAX_NUMBER = 1e6
"""Largest magnitude of any number in a show file: metres, seconds or degrees, far beyond any
show, and small enough that zones, lattices and timings computed from it stay finite."""
MAX_SHOW_S = 3600.0
"""Latest end [s] of a show's last hold: an hour, longer than any battery. A flight simulates
the whole show, so a longer one would run for hours."""
MAX_NAME_CHARS = 80


@dataclass(frozen=True)
class Formation:
    """One keyframe's formation before it is laid out for a number of drones."""

    what: str
    """Short description for reports: ``circle``, ``heart.svg``, ``contour of 10 points``."""
    spacing_m: float
    fill: bool
    rotation_rad: float
    center_m: FloatArray
    """Offset ``(3,)`` [m] of the formation's centre from the show origin."""
    shape: Shape | None = None
    contours: tuple[Contour, ...] = ()
    """Contours normalized to a largest side of 1 (scaled by ``size_m`` or to fit)."""
    points_m: FloatArray | None = None
    """Explicit slots ``(k, 3)`` [m], offsets from the show origin."""
    size_m: float | None = None

    def slots(self, n: int) -> FloatArray:
        """Slot offsets ``(n, 3)`` [m] from the show origin; InputDataError when n do not fit."""
        turn = _turn(self.rotation_rad)
        if self.shape is not None:
            offsets = formation_slots(self.shape, n, np.zeros(3), self.spacing_m)
        elif self.points_m is not None:
            if n > len(self.points_m):
                raise InputDataError(f"{self.what} has {len(self.points_m)} slots for {n} drones")
            keep = np.floor(np.arange(n) * (len(self.points_m) / n)).astype(np.intp)
            chosen: FloatArray = self.points_m[keep] @ turn.T + self.center_m
            return chosen
        else:
            size_m = self.size_m if self.size_m is not None else self.fitting_size_m(n)
            figure = scale_contours(list(self.contours), size_m)
            offsets = contour_slots(figure, n, self.spacing_m, self.fill)
            offsets -= 0.5 * (offsets.min(axis=0) + offsets.max(axis=0))
        placed: FloatArray = offsets @ turn.T + self.center_m
        return placed

    def fitting_size_m(self, n: int) -> float:
        """Smallest figure size [m] (its largest side) that holds ``n`` drones at the spacing."""
        contours = list(self.contours)
        if not self.fill:
            length_m = sum(c.length_m for c in contours)
            size_m = start_m = n * self.spacing_m / length_m
            # slots spread along a figure scaled about the origin are the unscaled ones, scaled,
            # and so is their closest distance; contour_slots takes the first vertex's layout
            # where it holds at the size found, else the best turn, which holds there
            closest_m = min_separation_m(best_turn(contours, n))
            while size_m * closest_m < self.spacing_m * (1 - 1e-9):
                size_m *= SIZE_GROWTH
                self._check_growth(size_m, start_m, n)
            return size_m

        def holds(size_m: float) -> bool:
            return how_many_fit(scale_contours(contours, size_m), self.spacing_m, True) >= n

        hi = start_m = self.spacing_m * (math.sqrt(n) + 2)
        while not holds(hi):
            hi *= 2.0
            self._check_growth(hi, start_m, n)
        lo = hi / 2.0
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if holds(mid) else (mid, hi)
        return hi

    def _check_growth(self, size_m: float, start_m: float, n: int) -> None:
        """InputDataError once the size needed is :data:`MAX_SIZE_GROWTH` times what the
        figure's length (or area) alone needs: its parts lie too close together."""
        if size_m > max(MAX_SIZE_GROWTH * start_m, MIN_REFUSED_SIZE_M):
            raise InputDataError(
                f"{self.what}: its outlines lie too close together to hold {n} drones "
                f"{self.spacing_m:g} m apart at any sensible size (over {size_m:.2g} m across): "
                "draw it with thicker lines or simpler, or fill it"
            )


@dataclass(frozen=True)
class Keyframe:
    """The formation to be in at ``time_s`` [s] and to hold for ``hold_s`` [s]."""

    number: int
    """1-based position in the file, as reports name it."""
    name: str
    time_s: float
    hold_s: float
    formation: Formation

    @property
    def label(self) -> str:
        """``keyframe 2 (star)``."""
        return f"keyframe {self.number} ({self.name})"


@dataclass(frozen=True)
class Show:
    """A parsed show file."""

    name: str
    height_m: float
    """Height [m] of the show origin."""
    keyframes: tuple[Keyframe, ...]
    zone_m: tuple[float, float, float] | None = None
    """The zone [m] the show is made for: the simulator's zone grows to it."""


@dataclass(frozen=True)
class ShowPlan:
    """A show laid out for ``n`` drones: ``slots_m[k, i]`` is drone ``i``'s offset [m] from the
    origin at keyframe ``k``; ``arrive_s[k]`` and ``leave_s[k]`` bound keyframe ``k``'s hold."""

    show: Show
    slots_m: FloatArray
    arrive_s: FloatArray
    leave_s: FloatArray

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return int(self.slots_m.shape[1])

    @property
    def origin_m(self) -> FloatArray:
        """The show origin ``(3,)`` [m; world frame]."""
        return np.array([0.0, 0.0, self.show.height_m])

    @property
    def start_s(self) -> float:
        """Time [s] of the first keyframe: the show clock starts there."""
        return float(self.arrive_s[0])

    @property
    def end_s(self) -> float:
        """Time [s] at which the last keyframe's hold ends."""
        return float(self.leave_s[-1])

    def offsets_at(self, t_s: float) -> tuple[FloatArray, FloatArray]:
        """Offsets ``(n, 3)`` [m] and their velocities ``(n, 3)`` [m/s] at show time ``t_s``
        (the first keyframe before its time, the last after its hold)."""
        k = int(np.searchsorted(self.arrive_s, t_s, side="right")) - 1
        if k < 0 or k == len(self.arrive_s) - 1 or t_s <= self.leave_s[k]:
            held = self.slots_m[max(k, 0)].copy()
            return held, np.zeros_like(held)
        duration_s = float(self.arrive_s[k + 1] - self.leave_s[k])
        s, rate = min_jerk((t_s - float(self.leave_s[k])) / duration_s)
        move = self.slots_m[k + 1] - self.slots_m[k]
        return self.slots_m[k] + s * move, (rate / duration_s) * move

    def extent_m(self) -> tuple[float, FloatArray, FloatArray]:
        """Largest horizontal distance [m] of a slot from the origin, and the lowest and highest
        offsets ``(3,)`` over every keyframe (what hand control must keep inside the zone)."""
        flat = self.slots_m.reshape(-1, 3)
        radius_m = float(np.max(np.linalg.norm(flat[:, :2], axis=1)))
        return radius_m, flat.min(axis=0), flat.max(axis=0)


def min_jerk(u: float) -> tuple[float, float]:
    """The minimum-jerk profile ``s = 10 u^3 - 15 u^4 + 6 u^5`` and ``ds/du``, ``u`` clipped to
    [0, 1]: zero speed and acceleration at both ends."""
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2), 30.0 * u**2 * (1.0 - u) ** 2


@dataclass
class KeyframeCheck:
    """What the validator found for one keyframe (and the transition into it)."""

    keyframe: Keyframe
    min_gap_m: float = math.nan
    longest_move_m: float = 0.0
    peak_speed_mps: float = 0.0
    peak_accel_mps2: float = 0.0
    clearance_m: float = math.inf
    problems: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ShowCheck:
    """The validation of a show for ``n_drones``; ``plan`` is None when a formation failed."""

    show: Show
    n_drones: int
    keyframes: tuple[KeyframeCheck, ...]
    plan: ShowPlan | None
    need_m: float
    """The least distance [m] between two drones: safety distance plus margin."""

    @property
    def ok(self) -> bool:
        """True when no keyframe has a problem."""
        return self.plan is not None and not any(k.problems for k in self.keyframes)

    def problems(self) -> list[str]:
        """One line per problem, each naming its keyframe."""
        return [f"{k.keyframe.label}: {p}" for k in self.keyframes for p in k.problems]

    def lines(self) -> list[str]:
        """The validation as a table, then the problems (or that the show may fly)."""
        out = [
            f"show {self.show.name!r}: {len(self.show.keyframes)} keyframes, "
            f"{self.n_drones} drones",
            f"  {'keyframe':<22} {'time s':>7} {'min gap m':>9} {'move m':>7} "
            f"{'peak m/s':>8} {'m/s^2':>6} {'clear m':>7}",
        ]
        for k in self.keyframes:
            clear = (
                "-"
                if math.isinf(k.clearance_m)
                else f">={self.need_m:.2f}"
                if k.clearance_m >= self.need_m
                else f"{k.clearance_m:.3f}"
            )
            out.append(
                f"  {k.keyframe.label:<22} {k.keyframe.time_s:>7.1f} {k.min_gap_m:>9.3f} "
                f"{k.longest_move_m:>7.2f} {k.peak_speed_mps:>8.2f} {k.peak_accel_mps2:>6.2f} "
                f"{clear:>7}"
            )
        problems = self.problems()
        out += [f"  REFUSED {line}" for line in problems] or ["  OK: every keyframe passes"]
        return out


def bundled_shows() -> dict[str, Path]:
    """The shows shipped in the package, by name (file stem)."""
    folder = Path(str(resources.files("swarmpaint") / "data" / "shows"))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def show_path(name: str) -> Path:
    """``name`` as a path: a file, or the name of a bundled show."""
    return bundled_shows().get(name, Path(name))


def load_show(path: str | Path) -> Show:
    """The show file ``path``; InputDataError, one line naming the file and key, when malformed."""
    text = read_text(path, "show file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputDataError(f"show file {path} is not valid TOML: {exc}") from None
    except ValueError:  # Python reads no integer of over 4300 digits
        raise InputDataError(
            f"show file {path} holds an integer of thousands of digits; no show needs one"
        ) from None
    return parse_show(data, Path(path).parent, str(path))


def parse_show(data: dict[str, Any], folder: Path, where: str = "show") -> Show:
    """A :class:`Show` from a parsed TOML table; files it names are read relative to ``folder``."""
    _unknown(data, SHOW_KEYS, where)
    frames = data.get("keyframe")
    if not isinstance(frames, list) or not frames:
        raise InputDataError(f"{where}: no [[keyframe]] tables; a show needs at least one")
    defaults = {
        "spacing_m": _number(data, "spacing_m", where, 0.6),
        "fill": _flag(data, "fill", where, False),
    }
    keyframes = tuple(
        _keyframe(k + 1, table, defaults, folder, f"{where}, keyframe {k + 1}")
        for k, table in enumerate(frames)
    )
    zone = data.get("zone_m")
    if zone is not None:
        zone = tuple(_vector(data, "zone_m", where, 3))
        if min(zone) <= 0:
            raise InputDataError(f"{where}: zone_m must be three positive sizes [m]")
    end_s = max(k.time_s + k.hold_s for k in keyframes)
    if end_s > MAX_SHOW_S:
        raise InputDataError(
            f"{where}: the last keyframe's hold ends at {end_s:.3g} s, later than {MAX_SHOW_S:g} "
            "s: split it into shorter shows"
        )
    return Show(
        name=_name(data, where, Path(where).stem),
        height_m=_number(data, "height_m", where, 2.0),
        keyframes=keyframes,
        zone_m=zone,
    )


def plan_show(show: Show, n: int) -> ShowPlan:
    """Every keyframe laid out for ``n`` drones and assigned from the one before (module
    docstring); InputDataError naming the first keyframe whose formation cannot hold them."""
    return _plan(show, n, lambda k, exc: _raise(k, exc))


def check_show(show: Show, n: int, cfg: Config, plan: ShowPlan | None = None) -> ShowCheck:
    """The validation of ``show`` for ``n`` drones under ``cfg`` (module docstring); ``plan``,
    where given, is ``plan_show(show, n)`` already made (planning thousands of drones takes
    seconds)."""
    checks = [KeyframeCheck(k) for k in show.keyframes]
    failed: list[bool] = []

    def note(k: int, exc: InputDataError) -> FloatArray:
        checks[k].problems.append(str(exc))
        failed.append(True)
        return np.full((n, 3), np.nan)

    plan = _plan(show, n, note) if plan is None else plan
    need_m = cfg.swarm.safety_distance_m + cfg.swarm.safety_margin_m
    lo, hi = goal_bounds(cfg)
    speed_mps = TRANSITION_SPEED_SHARE * cfg.swarm.max_speed_mps
    accel_mps2 = TRANSITION_SPEED_SHARE * cfg.swarm.max_accel_mps2
    for k, check in enumerate(checks):
        slots = plan.slots_m[k]
        if np.isnan(slots).any():
            continue
        check.min_gap_m = min_separation_m(slots) if n > 1 else math.inf
        if check.min_gap_m < need_m - 1e-9:
            explicit = show.keyframes[k].formation.points_m is not None
            check.problems.append(
                f"drones {check.min_gap_m:.3f} m apart, closer than the {need_m:.2f} m safety "
                "distance plus margin: "
                + ("move its slots apart" if explicit else "raise its spacing_m or size_m")
            )
        world = slots + plan.origin_m
        if np.any(world < lo - 1e-9) or np.any(world > hi + 1e-9):
            check.problems.append(
                f"slots reach x {world[:, 0].min():.1f}..{world[:, 0].max():.1f}, y "
                f"{world[:, 1].min():.1f}..{world[:, 1].max():.1f}, z {world[:, 2].min():.1f}.."
                f"{world[:, 2].max():.1f} m, outside the geofence's goal box x {lo[0]:.1f}.."
                f"{hi[0]:.1f}, y {lo[1]:.1f}..{hi[1]:.1f}, z {lo[2]:.1f}..{hi[2]:.1f} m: make it "
                "smaller, move it or enlarge the zone"
            )
        if k > 0 and not np.isnan(plan.slots_m[k - 1]).any():
            _check_transition(check, plan, k, need_m, speed_mps, accel_mps2)
    _check_times(show, checks)
    return ShowCheck(show, n, tuple(checks), None if failed else plan, need_m)


def _check_transition(
    check: KeyframeCheck,
    plan: ShowPlan,
    k: int,
    need_m: float,
    speed_mps: float,
    accel_mps2: float,
) -> None:
    """Speed, acceleration and clearance of the straight lines into keyframe ``k``."""
    starts, goals = plan.slots_m[k - 1], plan.slots_m[k]
    duration_s = float(plan.arrive_s[k] - plan.leave_s[k - 1])
    check.longest_move_m = float(np.max(np.linalg.norm(goals - starts, axis=1)))
    if duration_s <= 0:
        return  # _check_times names it
    check.peak_speed_mps = MIN_JERK_PEAK_SPEED * check.longest_move_m / duration_s
    check.peak_accel_mps2 = MIN_JERK_PEAK_ACCEL * check.longest_move_m / duration_s**2
    check.clearance_m = synchronized_clearance_m(starts, goals, need_m)
    if check.peak_speed_mps > speed_mps + 1e-9:
        check.problems.append(
            f"the transition needs {check.peak_speed_mps:.2f} m/s, more than {speed_mps:.2f} m/s "
            f"({TRANSITION_SPEED_SHARE:.0%} of swarm.max_speed_mps): give it at least "
            f"{MIN_JERK_PEAK_SPEED * check.longest_move_m / speed_mps:.1f} s"
        )
    if check.peak_accel_mps2 > accel_mps2 + 1e-9:
        check.problems.append(
            f"the transition needs {check.peak_accel_mps2:.2f} m/s^2, more than "
            f"{accel_mps2:.2f} m/s^2 ({TRANSITION_SPEED_SHARE:.0%} of swarm.max_accel_mps2): "
            f"give it at least {math.sqrt(MIN_JERK_PEAK_ACCEL * check.longest_move_m / accel_mps2):.1f} s"
        )
    if check.clearance_m < need_m - 1e-9:
        check.problems.append(
            f"two drones come {check.clearance_m:.3f} m close on the way in, less than "
            f"{need_m:.2f} m: set the slots of this keyframe and the one before at least "
            f"{capt_separation_m(need_m):.3f} m apart (spacing_m), and no two paths come closer"
        )


def _check_times(show: Show, checks: list[KeyframeCheck]) -> None:
    frames = show.keyframes
    for before, after, check in zip(frames, frames[1:], checks[1:], strict=False):
        if after.time_s <= before.time_s + before.hold_s:
            check.problems.append(
                f"time_s {after.time_s:g} is not after the end of {before.label}'s hold "
                f"({before.time_s + before.hold_s:g} s): keyframe times must increase"
            )


def _plan(show: Show, n: int, on_error: Callable[[int, InputDataError], FloatArray]) -> ShowPlan:
    if n < 1:
        raise InputDataError(f"a show needs at least one drone, got {n}")
    slots = np.empty((len(show.keyframes), n, 3))
    untangle_m = UNTANGLE_WITHIN_M
    previous: FloatArray | None = None
    for k, frame in enumerate(show.keyframes):
        try:
            here = frame.formation.slots(n)
        except InputDataError as exc:
            here = on_error(k, exc)
        if previous is not None and not np.isnan(previous).any() and not np.isnan(here).any():
            here = here[assign_slots(previous, here)]
            here = here[untangle(previous, here, untangle_m)]
        slots[k] = previous = here
    arrive = np.array([f.time_s for f in show.keyframes])
    leave = arrive + np.array([f.hold_s for f in show.keyframes])
    return ShowPlan(show, slots, arrive, leave)


def _raise(k: int, exc: InputDataError) -> FloatArray:
    raise InputDataError(f"keyframe {k + 1}: {exc}") from None


def _keyframe(
    number: int, table: Any, defaults: dict[str, Any], folder: Path, where: str
) -> Keyframe:
    if not isinstance(table, dict):
        raise InputDataError(f"{where}: must be a table of keys")
    _unknown(table, KEYFRAME_KEYS, where)
    named = [key for key in SOURCES if key in table]
    if len(named) != 1:
        raise InputDataError(
            f"{where}: name exactly one formation source of {', '.join(SOURCES)}, got "
            f"{', '.join(named) or 'none'}"
        )
    time_s = _number(table, "time_s", where)
    hold_s = _number(table, "hold_s", where, 0.0)
    if time_s < 0 or hold_s < 0:
        raise InputDataError(f"{where}: time_s and hold_s must not be negative")
    formation = _formation(named[0], table, defaults, folder, where)
    return Keyframe(number, _name(table, where, formation.what), time_s, hold_s, formation)


def _formation(
    source: str, table: dict[str, Any], defaults: dict[str, Any], folder: Path, where: str
) -> Formation:
    spacing_m = _number(table, "spacing_m", where, defaults["spacing_m"])
    if spacing_m <= 0:
        raise InputDataError(f"{where}: spacing_m must be positive")
    size = table.get("size_m")
    size_m = None if size is None else _number(table, "size_m", where)
    if size_m is not None and size_m <= 0:
        raise InputDataError(f"{where}: size_m must be positive")
    common: dict[str, Any] = {
        "spacing_m": spacing_m,
        "fill": _flag(table, "fill", where, defaults["fill"]),
        "rotation_rad": math.radians(_number(table, "rotation_deg", where, 0.0)),
        "center_m": np.array(_vector(table, "center_m", where, 3, [0.0, 0.0, 0.0])),
        "size_m": size_m,
    }
    value = table[source]
    if source == "shape":
        try:
            shape = Shape(str(value))
        except ValueError:
            names = ", ".join(s.value for s in Shape)
            raise InputDataError(f"{where}: unknown shape {value!r}; choose {names}") from None
        return Formation(shape.value, shape=shape, **common)
    if source == "points" or source == "csv":
        points = (
            read_points_csv(_file(folder, value, where))
            if source == "csv"
            else np.array(_points(value, where, 3))
        )
        what = f"{value}" if source == "csv" else f"{len(points)} points"
        return Formation(what, points_m=points, **common)
    if source == "svg":
        contours = read_svg_contours(
            _file(folder, value, where), _flag(table, "all_paths", where, True)
        )
        what = str(value)
    elif source == "image":
        contours = read_image_contours(_file(folder, value, where))
        what = str(value)
    else:
        closed = _flag(table, "closed", where, True)
        contours = [make_contour(_points(value, where, 2), closed, f"{where} contour")]
        what = f"contour of {len(contours[0].points_m)} points"
    return Formation(what, contours=tuple(normalized(contours)), **common)


def normalized(contours: list[Contour]) -> list[Contour]:
    """Contours scaled to a largest horizontal side of 1 (``size_m`` then sets it in metres)."""
    side = extent_m(contours)
    if side <= 0:
        raise InputDataError("the figure has no width: draw a larger one")
    return scale_contours(contours, 1.0 / side)


def _file(folder: Path, value: Any, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise InputDataError(f"{where}: a file name must be a string")
    return folder / value


def _unknown(table: dict[str, Any], allowed: frozenset[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise InputDataError(
            f"{where}: unknown key {extra[0]!r}; allowed: {', '.join(sorted(allowed))}"
        )


def _number(table: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    value = table.get(key, default)
    if value is None:
        raise InputDataError(f"{where}: {key} is missing")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputDataError(f"{where}: {key} must be a finite number, got {str(value)[:40]!r}")
    if not (isinstance(value, int) or math.isfinite(value)):
        raise InputDataError(f"{where}: {key} must be a finite number, got {value!r}")
    if abs(value) > MAX_NUMBER:
        shown = (
            f"{value:.3g}"
            if isinstance(value, float)
            else f"an integer of {len(str(value))} digits"
        )
        raise InputDataError(
            f"{where}: {key} = {shown} is beyond ±{MAX_NUMBER:g} (metres, seconds, degrees: no "
            "show needs more)"
        )
    return float(value)


def _name(table: dict[str, Any], where: str, default: str) -> str:
    """A show's or keyframe's name: a line of text, as reports print it."""
    value = table.get("name", default)
    if not isinstance(value, str) or not value.isprintable() or len(value) > MAX_NAME_CHARS:
        raise InputDataError(
            f"{where}: name must be a line of at most {MAX_NAME_CHARS} printable characters, "
            f"got {str(value)[:40]!r}"
        )
    return value


def _flag(table: dict[str, Any], key: str, where: str, default: bool) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise InputDataError(f"{where}: {key} must be true or false, got {value!r}")
    return value


def _vector(
    table: dict[str, Any], key: str, where: str, size: int, default: list[float] | None = None
) -> list[float]:
    value = table.get(key, default)
    if not isinstance(value, list) or len(value) != size:
        raise InputDataError(f"{where}: {key} must be a list of {size} numbers")
    return [_number({key: v}, key, where) for v in value]


def _points(value: Any, where: str, least: int) -> list[list[float]]:
    if not isinstance(value, list) or not value:
        raise InputDataError(f"{where}: points must be a list of [x, y] or [x, y, z] lists")
    rows = []
    for row in value:
        if not isinstance(row, list) or len(row) not in (least, 3):
            raise InputDataError(f"{where}: each point must be [x, y] or [x, y, z], got {row!r}")
        rows.append([_number({"point": v}, "point", where) for v in row])
    if len({len(r) for r in rows}) != 1:
        raise InputDataError(f"{where}: every point must have the same number of coordinates")
    return rows


def _turn(angle_rad: float) -> FloatArray:
    """Rotation ``(3, 3)`` by ``angle_rad`` about the vertical axis (x towards y)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
