"""Operator modes, command records and the gesture map per mode (paper III.A, docs/gestures.md).

The map comes from the ``[session]`` section of the configuration: each field
``<mode>_<command>`` names the gesture that triggers ``command`` in ``mode``. Every binding has a
hold time: take off ``gestures.takeoff_hold_s``, land ``gestures.land_hold_s``, pen, eraser, the
answers to a shape suggestion (accept the shape, keep the stroke) and formation mode's figure pen
and its answer (fly the figure) ``session.edit_hold_s``, every other command ``gestures.hold_s``.

Land is one gesture away from every airborne mode: in drawing, path-flying and formation modes
the ``back`` gesture is, by default, the hover mode's land gesture, and ``back`` is *chainable*:
the hold that fired it keeps counting, so holding thumbs up returns to hover after
``gestures.hold_s`` and lands once it has been held ``gestures.land_hold_s`` in all.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError
from swarmpaint.gestures.types import Gesture


class Mode(StrEnum):
    """What the operator is doing; each mode has its own gestures."""

    LANDED = "landed"
    TAKING_OFF = "taking_off"
    HOVER = "hover"
    DRAW = "draw"
    FLY_PATH = "fly_path"
    FORMATION = "formation"
    LANDING = "landing"
    EMERGENCY = "emergency"


AIRBORNE_MODES = frozenset({Mode.HOVER, Mode.DRAW, Mode.FLY_PATH, Mode.FORMATION})
"""Modes in which the swarm is up and under the operator's control."""


@dataclass(frozen=True)
class Command:
    """One command the session executed, for the ordered command list of a run."""

    t_s: float
    """Session time when it was executed [s]."""
    name: str
    """What was done, e.g. ``take_off``, ``draw_mode``, ``pen_down``, ``fly_path``, ``triangle``."""
    source: str
    """``gesture``, ``operator`` (button or key), ``mouse``, ``safety`` (hand lost) or
    ``assist`` (shape assist put a fitted shape in by itself: ``trajectory.shape_assist =
    "automatic"``)."""
    mode: Mode
    """The mode after the command."""


@dataclass(frozen=True)
class Binding:
    """A gesture that fires ``command`` once held ``hold_s`` seconds."""

    command: str
    hold_s: float
    chainable: bool = False
    """When True, the same hold may go on to fire the next mode's binding (back, then land)."""


_FIELDS: dict[Mode, tuple[tuple[str, str, str], ...]] = {
    Mode.LANDED: (("landed_take_off", "take_off", "takeoff"),),
    Mode.TAKING_OFF: (("hover_land", "land", "land"),),
    Mode.HOVER: (
        ("hover_land", "land", "land"),
        ("hover_draw", "draw_mode", "mode"),
        ("hover_formation", "formation_mode", "mode"),
    ),
    Mode.DRAW: (
        ("draw_pen_down", "pen_down", "edit"),
        ("draw_pen_up", "pen_up", "edit"),
        ("draw_erase", "erase", "edit"),
        ("draw_clear", "clear_path", "mode"),
        ("draw_fly", "fly_path", "mode"),
        ("draw_back", "back", "back"),
        ("draw_accept_shape", "accept_shape", "edit"),
        ("draw_keep_stroke", "keep_stroke", "edit"),
    ),
    Mode.FLY_PATH: (("draw_back", "back", "back"),),
    Mode.FORMATION: (
        ("formation_line", "line", "mode"),
        ("formation_triangle", "triangle", "mode"),
        ("formation_square", "square", "mode"),
        ("formation_follow", "follow", "mode"),
        ("formation_freeze", "freeze", "mode"),
        ("formation_back", "back", "back"),
        ("formation_figure", "draw_figure", "edit"),
        ("formation_fly_figure", "fly_figure", "edit"),
    ),
}


class GestureMap:
    """Which gesture does what in each mode, with its hold time; built from a :class:`Config`."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.bindings = {mode: _mode_bindings(cfg, mode) for mode in Mode}

    def binding(self, mode: Mode, gesture: Gesture) -> Binding | None:
        """The binding of ``gesture`` in ``mode``, or None when it does nothing there."""
        return self.bindings[mode].get(gesture)

    def gesture_for(self, mode: Mode, command: str) -> Gesture | None:
        """The gesture that fires ``command`` in ``mode``, if any."""
        for gesture, b in self.bindings[mode].items():
            if b.command == command:
                return gesture
        return None

    def rows(self) -> list[dict[str, str | float]]:
        """The map as rows for the operator screen: mode, gesture, command, hold_s.

        A chainable ``back`` adds a ``land`` row: keep holding to land.
        """
        rows: list[dict[str, str | float]] = []
        land = self.bindings[Mode.HOVER]
        for mode, table in self.bindings.items():
            for gesture, b in table.items():
                shown = [b]
                then = land.get(gesture)
                if b.chainable and then is not None and then.command == "land":
                    shown.append(then)
                rows += [
                    {
                        "mode": str(mode),
                        "gesture": str(gesture),
                        "command": c.command,
                        "hold_s": c.hold_s,
                    }
                    for c in shown
                ]
        return rows


def _hold_s(cfg: Config, kind: str) -> float:
    g = cfg.gestures
    table = {"takeoff": g.takeoff_hold_s, "land": g.land_hold_s, "edit": cfg.session.edit_hold_s}
    return table.get(kind, g.hold_s)


def _mode_bindings(cfg: Config, mode: Mode) -> dict[Gesture, Binding]:
    table: dict[Gesture, Binding] = {}
    owner: dict[Gesture, str] = {}
    for field_name, command, kind in _FIELDS.get(mode, ()):
        gesture = Gesture(getattr(cfg.session, field_name))
        if gesture in table:
            raise ConfigError(
                f"session.{field_name} = {gesture.value!r} is also session.{owner[gesture]}: "
                f"each gesture may do one thing in {mode.value} mode; choose another gesture"
            )
        owner[gesture] = field_name
        table[gesture] = Binding(command, _hold_s(cfg, kind), chainable=kind == "back")
    return table
