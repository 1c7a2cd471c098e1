"""Flying shows and formation files: zone, validation and the scripted show mission (issue 12).

- :func:`load_checked_show`: a show file validated for ``n`` drones in the zone it flies in
  (:func:`show_zone`: in the simulator the zone grows to the show's ``zone_m`` and to what the
  drones' floor grid and the formations need; on Crazyflies it is the configured geofence);
  FlightError listing every keyframe that fails.
- :func:`formation_show`: ``fly --formation FILE.svg|FILE.csv`` as a one-keyframe show: an
  SVG's paths scaled to the flight plane less FORMATION_MARGIN on each side and spread with
  :mod:`swarmpaint.swarm.contours`, or a CSV's explicit slots.
- :func:`fly_show`: take off, fly the show on :class:`~swarmpaint.swarm.show_fleet.ShowFleet`
  to its end, land; the mission record as ``swarmpaint fly`` writes it.
- :func:`show_demo_script` and :func:`show_fleet_factory`: ``demo --show``, the show flown
  through the whole hand pipeline with a scripted hand that moves, turns and scales it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from swarmpaint import config
from swarmpaint.app.backends import make_backend
from swarmpaint.app.mission import MAX_ZONE_M, ZONE_SLACK_M
from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, FlightError, InputDataError
from swarmpaint.experiments.make_demo_recording import HandAt, Segment
from swarmpaint.experiments.report import MissionRecord, MissionRecorder, kept_on_failure
from swarmpaint.gestures.types import Gesture
from swarmpaint.swarm.fleet import (
    MIN_JERK_PEAK_SPEED,
    TRANSITION_SPEED_SHARE,
    FleetPhase,
    FleetState,
)
from swarmpaint.swarm.formation_files import (
    IMAGE_SUFFIXES,
    read_image_contours,
    read_points_csv,
    read_svg_contours,
)
from swarmpaint.swarm.safety import goal_bounds
from swarmpaint.swarm.show_fleet import ShowFleet
from swarmpaint.swarm.shows import (
    Formation,
    Keyframe,
    Show,
    ShowCheck,
    ShowPlan,
    check_show,
    load_show,
    normalized,
    plan_show,
)
from swarmpaint.vehicles.layout import floor_grid

SHOW_PHASES = ("take_off", "show", "land")
"""The phases of a show mission, in order."""
FORMATION_MARGIN = 0.1
"""Share of the flight plane's width left free on each side of a formation file's figure."""
FORMATION_HOLD_S = 1.0
"""A formation file's formation is held this long [s] before landing."""


def show_zone(cfg: Config, show: Show, n: int, plan: ShowPlan | None = None) -> Config:
    """``cfg`` with its zone grown (simulator only, never shrunk) to the show's ``zone_m`` and to
    hold the floor grid of ``n`` drones and every keyframe (of ``plan``, planned here where not
    given); ConfigError beyond MAX_ZONE_M."""
    if cfg.vehicle.backend != "simulator":
        return cfg
    big = config.ZoneConfig(size_x_m=MAX_ZONE_M, size_y_m=MAX_ZONE_M)
    floor_half_m = float(np.abs(floor_grid(n, big, cfg.vehicle.floor_spacing_m)[:, :2]).max())
    plan = plan_show(show, n) if plan is None else plan
    radius_m, _, high = plan.extent_m()
    half_m = max(floor_half_m, radius_m) + cfg.zone.margin_m + cfg.swarm.goal_margin_m
    size_m = math.ceil(2 * (half_m + ZONE_SLACK_M) * 10) / 10
    top_m = show.height_m + float(high[2]) + cfg.zone.margin_m + cfg.swarm.goal_margin_m
    if size_m > MAX_ZONE_M:
        raise ConfigError(
            f"the show with {n} drones needs a {size_m:.4g} m wide zone, more than "
            f"{MAX_ZONE_M:.0f} m: use fewer drones or smaller spacings"
        )
    wanted = show.zone_m or (0.0, 0.0, 0.0)
    zone = cfg.zone
    return cfg.replace(
        "zone",
        size_x_m=max(zone.size_x_m, size_m, wanted[0]),
        size_y_m=max(zone.size_y_m, size_m, wanted[1]),
        size_z_m=max(zone.size_z_m, math.ceil((top_m + ZONE_SLACK_M) * 10) / 10, wanted[2]),
    )


def zoned_check(cfg: Config, show: Show, n: int) -> tuple[ShowCheck, Config]:
    """:func:`check_show` of ``show`` for ``n`` drones in the zone :func:`show_zone` grows for
    it, and that config; the show is planned once for both."""
    plan = plan_show(show, n) if cfg.vehicle.backend == "simulator" else None
    cfg = show_zone(cfg, show, n, plan)
    return check_show(show, n, cfg, plan), cfg


def load_checked_show(path: str | Path, cfg: Config, n: int) -> tuple[ShowPlan, Config]:
    """The show file ``path`` planned and validated for ``n`` drones in :func:`show_zone`;
    FlightError listing every keyframe that fails."""
    check, cfg = zoned_check(cfg, load_show(path), n)
    return checked(check), cfg


def checked(check: ShowCheck) -> ShowPlan:
    """The plan of a passing check; FlightError naming the problem otherwise (one line per
    problem where there are several)."""
    if check.plan is None or not check.ok:
        problems = check.problems()
        lines = f" {problems[0]}" if len(problems) == 1 else "".join(f"\n  - {p}" for p in problems)
        raise FlightError(f"show {check.show.name!r} refused before flight:{lines}")
    return check.plan


def formation_show(path: str | Path, cfg: Config, n: int, fill: bool = False) -> Show:
    """``path`` (``.svg``, an image or ``.csv``) as a one-keyframe show at
    ``swarm.takeoff_height_m``.

    An SVG's or an image's figure spans the goal box's narrower side less FORMATION_MARGIN on each
    side (the simulator's zone first grows to what ``n`` drones need at ``swarm.spacing_m``); CSV
    slots are world positions [m] used as they are.
    """
    suffix = Path(path).suffix.lower()
    height_m = cfg.swarm.takeoff_height_m
    swarm = cfg.swarm
    spacing_m = max(swarm.spacing_m, swarm.safety_distance_m + swarm.safety_margin_m)
    base = Formation(Path(path).name, spacing_m, fill, 0.0, np.zeros(3))
    if suffix == ".csv":
        points = read_points_csv(path) - np.array([0.0, 0.0, height_m])
        formation = dataclasses.replace(base, points_m=points)
    elif suffix == ".svg" or suffix in IMAGE_SUFFIXES:
        read = read_svg_contours if suffix == ".svg" else read_image_contours
        formation = dataclasses.replace(base, contours=tuple(normalized(read(path))))
        needed_m = formation.fitting_size_m(n) / (1 - 2 * FORMATION_MARGIN)
        probe = Show(
            "probe",
            height_m,
            (Keyframe(1, "probe", 0.0, 0.0, dataclasses.replace(formation, size_m=needed_m)),),
        )
        lo, hi = goal_bounds(show_zone(cfg, probe, n))
        size_m = (1 - 2 * FORMATION_MARGIN) * float(np.min((hi - lo)[:2]))
        formation = dataclasses.replace(
            formation, size_m=max(size_m, needed_m * (1 - 2 * FORMATION_MARGIN))
        )
    else:
        raise InputDataError(
            f"formation file {path}: unknown kind {suffix or '(no suffix)'}; use .svg, .csv or "
            f"an image ({', '.join(IMAGE_SUFFIXES)})"
        )
    frame = Keyframe(1, Path(path).name, 0.0, FORMATION_HOLD_S, formation)
    return Show(Path(path).stem, height_m, (frame,))


def fly_show(
    cfg: Config,
    plan: ShowPlan,
    seed: int = 0,
    on_tick: Callable[[FleetState], None] | None = None,
) -> MissionRecord:
    """Take off, fly ``plan`` to its end, land; the record of the flight."""
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    recorder = MissionRecorder(cfg.swarm.safety_distance_m, cfg.zone)
    backend = make_backend(cfg, plan.n_drones, seed=seed)

    def until(fleet: ShowFleet, done: Callable[[], bool], what: str, timeout_s: float) -> None:
        for _ in range(math.ceil(timeout_s / dt_s)):
            if done():
                recorder.completed(what)
                return
            state = fleet.step(dt_s)
            recorder.record(state)
            if on_tick is not None:
                on_tick(state)
        raise FlightError(f"show phase {what} did not finish within {timeout_s:.0f} s")

    with kept_on_failure(recorder), ShowFleet(backend, cfg, plan) as fleet:
        recorder.record(fleet.state)
        fleet.take_off()
        until(fleet, lambda: fleet.is_idle, "take_off", 120.0)
        centre = fleet.state.positions_m.mean(axis=0)
        fleet.go_to_formation("grid", centre, cfg.swarm.spacing_m)
        limit_s = 300.0 + 2.0 * (plan.end_s + approach_s(plan, cfg))
        until(fleet, lambda: fleet.show_done, "show", limit_s)
        fleet.land()
        until(fleet, lambda: fleet.phase is FleetPhase.LANDED, "land", 120.0)
    return recorder.finish()


def show_fleet_factory(plan: ShowPlan) -> Callable[[Config], ShowFleet]:
    """A fleet factory for :func:`swarmpaint.app.operator_runs.run_recording`: the fleet of
    ``cfg`` flying ``plan`` as its formation."""

    def make(cfg: Config) -> ShowFleet:
        return ShowFleet(make_backend(cfg, plan.n_drones), cfg, plan)

    return make


def approach_s(plan: ShowPlan, cfg: Config) -> float:
    """An upper bound of the flight [s] from anywhere in the zone to the show's first keyframe:
    its farthest slot from the zone's farthest corner, at the transitions' peak speed."""
    radius_m, _, _ = plan.extent_m()
    reach_m = radius_m + 0.5 * math.hypot(cfg.zone.size_x_m, cfg.zone.size_y_m)
    return MIN_JERK_PEAK_SPEED * reach_m / (TRANSITION_SPEED_SHARE * cfg.swarm.max_speed_mps)


def show_demo_script(plan: ShowPlan, cfg: Config) -> list[Segment]:
    """The scripted hand of ``demo --show``: take off, formation mode, triangle (which starts the
    show), follow the hand while it moves, turns and spreads the show, hold to the show's end,
    freeze, land. The follow lasts the show plus an upper bound of the flight to its first
    keyframe, so the whole show is flown before the hand lands the swarm."""
    show_s = approach_s(plan, cfg) + plan.end_s - plan.start_s
    centre = HandAt(pinch=0.3)
    moved = HandAt(palm_px=(400.0, 215.0), pinch=0.3)
    turned = dataclasses.replace(moved, roll_rad=0.4)
    spread = dataclasses.replace(turned, pinch=0.6)

    def blend(a: HandAt, b: HandAt) -> Callable[[float], HandAt]:
        def at(u: float) -> HandAt:
            palm = (1 - u) * np.array(a.palm_px) + u * np.array(b.palm_px)
            return HandAt(
                (float(palm[0]), float(palm[1])),
                a.palm_size_px + u * (b.palm_size_px - a.palm_size_px),
                a.roll_rad + u * (b.roll_rad - a.roll_rad),
                a.pinch + u * (b.pinch - a.pinch),
            )

        return at

    move_s = max(10.0, 0.15 * show_s)
    return [
        Segment("no hand", 1.0, None),
        Segment("take off (thumbs up held)", 1.8, Gesture.THUMBS_UP),
        Segment("swarm climbs", 6.0, None),
        Segment("formation mode (rock)", 1.2, Gesture.ROCK),
        Segment("start the show (three)", 1.2, Gesture.THREE),
        Segment("follow the hand (five)", 4.0, Gesture.FIVE, blend(centre, centre)),
        Segment("move the show", move_s, Gesture.FIVE, blend(centre, moved)),
        Segment("turn the show", move_s, Gesture.FIVE, blend(moved, turned)),
        Segment("scale the show", move_s, Gesture.FIVE, blend(turned, spread)),
        Segment(
            "hold to the end", max(5.0, show_s - 3 * move_s), Gesture.FIVE, blend(spread, spread)
        ),
        Segment("freeze (okay)", 1.2, Gesture.OKAY, blend(spread, spread)),
        Segment("back and land (thumbs up held)", 2.4, Gesture.THUMBS_UP),
        Segment("swarm lands", 12.0, None),
    ]
