"""The operator session: a state machine from (stable gesture, hand pose) to fleet commands.

Paper III.A (swarm guidance procedure) with the default gesture map (docs/gestures.md), kept in the
``[session]`` configuration (see :mod:`swarmpaint.session.modes`). Modes::

    LANDED --take_off--> TAKING_OFF --(fleet hovering)--> HOVER
    HOVER --draw_mode--> DRAW --fly_path--> FLY_PATH --(path flown)--> HOVER
    HOVER --formation_mode--> FORMATION (line / triangle / square / follow / freeze)
    DRAW, FLY_PATH, FORMATION --back--> HOVER --land--> LANDING --(landed)--> LANDED
    any mode --emergency_land (operator)--> EMERGENCY --(landed)--> LANDED

Safety rules:

- every command needs its gesture held for the binding's hold time (shown as ``pending``), and a
  hold fires once: the gesture must change before it fires again (except the chainable ``back``,
  so holding thumbs up lands from every mode);
- a ``none`` hand (or an unmapped gesture) does nothing;
- losing the hand for ``gestures.hand_lost_s`` holds the swarm in place (``fleet.hover()``),
  lifts the pen and stops following; take-off and landing are not interrupted;
- failsafe: with no sign of the operator (no hand seen, no action from the operator screen) for
  ``session.hand_lost_land_s`` the swarm lands (a ``land`` command from ``safety``); the snapshot's
  ``failsafe`` counts down to it;
- a command that the fleet or the path processing refuses leaves the session in the safe mode of
  the fleet's phase (hover when airborne, the motion stopped; landed on the ground), never in the
  mode the command was given in, where the next gestures would mean something else; the
  snapshot's ``notice`` says what was refused, why, and where the session went;
- the operator's emergency land always works and overrides everything;
- the hand only sets goals; the fleet and its controller keep drones in the geofence and apart,
  and the formation pose is clamped so that every slot lies in the geofence.

Shape assist (``trajectory.shape_assist``, :mod:`swarmpaint.session.shape_assist`): when a stroke
ends in drawing mode (pen up, the pen held still for ``trajectory.assist_hold_s``, the hand lost)
or a mouse stroke arrives, the session fits the shape it meant. ``suggest`` keeps the fitted shape
as :attr:`OperatorSession.suggestion` (shown on the operator screen) until it is answered:
``accept_shape`` puts it in the stroke's place, ``keep_stroke`` keeps the stroke as drawn, and any
other change (a new stroke, erase, clear, flying the path, leaving drawing mode) keeps the stroke
as drawn too. A suggested mouse stroke puts the session in drawing mode and is flown once
answered. ``automatic`` puts the shape in at once (command ``accept_shape`` from ``assist``);
``off`` fits nothing. A free curve is never replaced.

In formation mode a mouse stroke, or a stroke drawn by the hand's figure pen (``draw_figure``,
``one`` by default: the index tip draws for as long as the hand shows it), is a figure for the
swarm (:mod:`swarmpaint.session.figures`). It is offered as :attr:`OperatorSession.figure`, with
the drones' slots and how many fit, in the snapshot's ``path.suggestion`` (the figure being drawn
is ``path.figure_px``); ``fly_figure`` (``rock`` by default, or the ``accept_shape`` key) flies
the swarm into it; ``discard_figure`` (the ``keep_stroke`` key), a named shape or a new figure
discards it, and leaving formation mode drops it.
"""

from __future__ import annotations

import copy
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import FlightError, InputDataError
from swarmpaint.gestures.pose import HandPose
from swarmpaint.gestures.types import Gesture, GestureEstimate
from swarmpaint.session.figures import FigureOffer, offer_figure
from swarmpaint.session.formation_control import FormationPose, HandFormationMapper
from swarmpaint.session.modes import AIRBORNE_MODES, Command, GestureMap, Mode
from swarmpaint.session.shape_assist import (
    FittedShape,
    ShapeSuggestion,
    StillPen,
    fit_shape,
    on_screen,
)
from swarmpaint.swarm.formations import Layout, Shape
from swarmpaint.swarm.safety import outside_geofence
from swarmpaint.trajectory.editing import DrawnPath
from swarmpaint.trajectory.processing import process_path
from swarmpaint.trajectory.types import MAX_PATH_POINTS, TimedPath

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
_EPS_S = 1e-9
_MOVING_PHASES = frozenset({"following_path", "formation"})
_SAFE_MODES = {
    "landed": Mode.LANDED,
    "taking_off": Mode.TAKING_OFF,
    "landing": Mode.LANDING,
    "emergency": Mode.EMERGENCY,
}
"""The safe mode of each fleet phase after a refusal; every other phase (airborne): hover."""
_FAILSAFE_MODES = AIRBORNE_MODES | {Mode.TAKING_OFF}
"""Modes in which losing the operator for ``session.hand_lost_land_s`` lands the swarm."""
_DOING = {
    "hovering": "swarm holding position",
    "following_path": "swarm flying the path",
    "formation": "swarm flying to its formation",
    "taking_off": "swarm taking off",
}

COMMAND_HISTORY = 256
"""Most executed commands the session keeps (the latest ones); ``commands_total`` counts all."""
EVENTS_KEPT = 12
"""Event lines kept for the operator screen (the latest ones)."""
FIGURE_STEP_PX = 1.0
"""The figure pen adds the tip once it has moved this far [px]: a pen held still adds nothing."""
NOTICE_S = 10.0
"""How long a notice stays in the operator-screen snapshot [s]."""


@dataclass(frozen=True)
class Notice:
    """Something the operator must see at once: a refused or ignored command, or the failsafe."""

    t_s: float
    """Session time when it happened [s]."""
    kind: str
    """``refused`` (the fleet or the path processing refused it; the session went to a safe
    mode), ``ignored`` (not possible in this mode; nothing changed), ``failsafe`` or ``info``
    (how an operator request ended, e.g. a calibration)."""
    command: str
    """The command concerned, e.g. ``fly_path``, ``take_off``, ``land``."""
    text: str
    """One line for the screen: what happened, why, and the mode the session is in now."""

    def as_dict(self, now_s: float) -> dict[str, Any]:
        """The snapshot's ``notice`` field, with its age [s]."""
        return {
            "kind": self.kind,
            "command": self.command,
            "text": self.text,
            "t_s": self.t_s,
            "age_s": round(now_s - self.t_s, 3),
        }


class StableView(Protocol):
    """What the session reads of a stabilized gesture (:class:`gestures.stabilizer.StableGesture`)."""

    @property
    def gesture(self) -> Gesture: ...
    @property
    def confidence(self) -> float: ...
    @property
    def held_s(self) -> float: ...
    @property
    def hand_present(self) -> bool: ...


class FleetView(Protocol):
    """What the session reads of a fleet state (:class:`swarmpaint.swarm.fleet.FleetState`)."""

    @property
    def phase(self) -> str: ...
    @property
    def positions_m(self) -> FloatArray: ...
    @property
    def goals_m(self) -> FloatArray: ...
    @property
    def airborne(self) -> npt.NDArray[np.bool_]: ...
    @property
    def min_separation_m(self) -> float: ...


class FleetControl(Protocol):
    """The fleet commands the session issues (:class:`swarmpaint.swarm.fleet.Fleet`)."""

    @property
    def state(self) -> Any: ...
    @property
    def is_idle(self) -> bool: ...
    def take_off(self, height_m: float | None = None) -> None: ...
    def land(self) -> None: ...
    def hover(self) -> None: ...
    def emergency_land(self) -> None: ...
    def follow_path(
        self,
        path: TimedPath,
        shape: Shape | None = ...,
        spacing_m: float | None = ...,
        rotation_rad: float = ...,
    ) -> None: ...
    def go_to_formation(
        self, shape: Layout, center_m: FloatArray, spacing_m: float, rotation_rad: float
    ) -> None: ...
    def set_formation_pose(
        self, center_m: FloatArray, spacing_m: float, rotation_rad: float
    ) -> None: ...


def _phase(fleet: FleetControl) -> str:
    """The fleet phase now, as a lower-case string (FleetPhase is a StrEnum).

    ``Fleet.phase`` changes as soon as a command is given; ``state.phase`` after the next tick.
    """
    phase = getattr(fleet, "phase", None)
    return str(fleet.state.phase if phase is None else phase).lower()


class OperatorSession:
    """Turns the operator's gestures, hand pose, buttons and mouse into fleet commands."""

    def __init__(self, cfg: Config, fleet: FleetControl) -> None:
        self.cfg = cfg
        self.fleet = fleet
        self.gesture_map = GestureMap(cfg)
        self.mode = _SAFE_MODES.get(_phase(fleet), Mode.HOVER)
        """The safe mode of the fleet's phase: an operator joining a swarm on the bus that is
        flying starts in hover mode, where Land works, not in landed mode."""
        self.path = DrawnPath()
        self.path_from_mouse = False
        self.processed_path: TimedPath | None = None
        self.commands: deque[Command] = deque(maxlen=COMMAND_HISTORY)
        """The latest executed commands, oldest first (at most :data:`COMMAND_HISTORY`)."""
        self.commands_total = 0
        """Every command executed in this session."""
        self.events: deque[str] = deque(maxlen=EVENTS_KEPT)
        self.notice: Notice | None = None
        """The latest notice (shown for :data:`NOTICE_S`)."""
        self.refusals = 0
        """Commands refused by the fleet or the path processing."""
        self.camera_ok = True
        """Set by the run loop: False while no camera frames arrive (the failsafe names it)."""
        self.shape: Layout | None = None
        self.formation: FormationPose | None = None
        self.following = False
        self.pen_is_down = False
        self.erasing = False
        self.paths_flown = 0
        self.formations_reached = 0
        self._mapper: HandFormationMapper | None = None
        self._t_s = 0.0
        self._last_hand_s = -np.inf
        self._last_operator_s = -np.inf
        self._hand_lost = True
        self._hold = Gesture.NONE
        self._hold_start_s = 0.0
        self._hold_used = False
        self._pending: dict[str, Any] | None = None
        self._stable: StableView | None = None
        self._raw: GestureEstimate | None = None
        self._awaiting_formation = False
        self._suggestion: ShapeSuggestion | None = None
        self._figure: FigureOffer | None = None
        """A figure drawn in formation mode, shown with its slots until answered."""
        self._figure_stroke: list[list[float]] | None = None
        """The figure the hand is drawing in formation mode, ``[x, y]`` [screen px] (as the
        snapshot sends it, so a frame copies a list and converts nothing); None: not drawing."""
        self._follow_ups: list[Callable[[], object]] = []
        """Work that follows the command being executed (an assist after pen up, a mouse path
        flown once its suggestion is answered)."""
        self._still = StillPen(cfg.session.pen_still_px, cfg.trajectory.assist_hold_s)
        self._assisted_at = -1
        """:attr:`DrawnPath.revision` after the last fit: a path not drawn on since is not
        fitted again (a stroke is offered once, whatever ends it)."""

    # -- the per-frame update -------------------------------------------------------------

    def update(
        self,
        stable: StableView,
        pose: HandPose | None,
        t_s: float,
        raw: GestureEstimate | None = None,
    ) -> list[Command]:
        """One tick at session time ``t_s``: returns the commands executed in it, in order.

        ``pose`` is None when no hand is seen in this frame; ``raw`` is the unsmoothed
        classification, shown on the operator screen.
        """
        self._t_s, self._stable, self._raw = t_s, stable, raw
        fired: list[Command] = []
        self._track_fleet()
        self._track_hand(pose, fired)
        self._failsafe(fired)
        present = pose is not None and stable.hand_present
        gesture = stable.gesture if present else Gesture.NONE
        self._track_hold(gesture, stable.held_s if present else 0.0)
        self._fire_held(gesture, fired)
        if pose is not None:
            fired.extend(self._continuous(gesture, pose))
        self._settle_suggestion()
        return fired

    def advance(self, t_s: float) -> list[Command]:
        """Between camera frames: move the clock on, follow the fleet, time out a lost hand."""
        self._t_s = t_s
        fired: list[Command] = []
        self._track_fleet()
        if self._t_s - self._last_hand_s + _EPS_S >= self.cfg.gestures.hand_lost_s:
            self._track_hand(None, fired)
        self._failsafe(fired)
        self._settle_suggestion()
        return fired

    def _track_hold(self, gesture: Gesture, held_s: float) -> None:
        if gesture != self._hold:
            self._hold = gesture
            self._hold_start_s = self._t_s - max(held_s, 0.0)
            self._hold_used = False

    def _fire_held(self, gesture: Gesture, fired: list[Command]) -> None:
        self._pending = None
        binding = self.gesture_map.binding(self.mode, gesture)
        if binding is None or self._hold_used or not self._available(binding.command):
            return
        elapsed = self._t_s - self._hold_start_s
        if elapsed + _EPS_S < binding.hold_s:
            self._pending = {"command": binding.command, "progress": elapsed / binding.hold_s}
            return
        self._hold_used = not binding.chainable
        fired.extend(self._execute(binding.command, "gesture"))

    def _available(self, command: str) -> bool:
        if command == "draw_figure":
            return self._figure_stroke is None
        if command == "pen_down":
            return not self.pen_is_down
        if command == "pen_up":
            return self.pen_is_down
        if command in ("accept_shape", "keep_stroke"):
            return self.suggestion is not None
        if command == "fly_figure":
            return self.figure is not None
        return True

    def _continuous(self, gesture: Gesture, pose: HandPose) -> list[Command]:
        """Drawing and following: what the hand does frame by frame; returns assist commands."""
        fired: list[Command] = []
        if self.mode == Mode.DRAW:
            tip = self._on_screen(pose.index_tip_px)
            pen = self.gesture_map.gesture_for(Mode.DRAW, "pen_down")
            if self.pen_is_down and self._shows(gesture, pen) and not self._still.resting(tip):
                palm = pose.palm_size_px if self.cfg.session.draw_depth else None
                self.path.append(float(tip[0]), float(tip[1]), self._t_s, palm)
                fired += self._pen_rested(tip)
            erase_gesture = self.gesture_map.gesture_for(Mode.DRAW, "erase")
            self.erasing = self.erasing and gesture == erase_gesture
            if self.erasing:
                self.path.erase_near(
                    float(tip[0]), float(tip[1]), self.cfg.trajectory.erase_radius_px
                )
        if self.mode == Mode.FORMATION and self._figure_stroke is not None:
            self._draw_figure_stroke(gesture, pose)
        follow_gesture = self.gesture_map.gesture_for(Mode.FORMATION, "follow")
        if self.mode == Mode.FORMATION and self.following and self._shows(gesture, follow_gesture):
            self._send_formation(self._formation_mapper().update(pose, self._t_s, self._shape()))
        return fired

    def _shows(self, gesture: Gesture, wanted: Gesture | None) -> bool:
        """The hand shows ``wanted`` in this frame: stabilized and raw. The stabilizer lags a
        change of gesture, and a hand already showing another one is not the pen or the follow
        hand: its tip would draw a hook at the end of a stroke, its pose move the formation."""
        return gesture == wanted and (self._raw is None or self._raw.gesture == wanted)

    def _pen_rested(self, tip: FloatArray) -> list[Command]:
        """With shape assist on, a pen held still ends the stroke, which is then fitted; the
        pen stays down, and the next stroke begins where the tip moves off that spot."""
        if self.cfg.trajectory.shape_assist == "off" or not self._still.rested(tip, self._t_s):
            return []
        self._note("pen held still: stroke ended")
        ended = self.path.pen_up()
        self.path.pen_down()
        return self._assist_stroke("hand") if ended else []

    def _on_screen(self, point_px: FloatArray) -> FloatArray:
        return on_screen(point_px, self.cfg)

    # -- the fleet and the hand -----------------------------------------------------------

    def _track_fleet(self) -> None:
        phase, idle = _phase(self.fleet), self.fleet.is_idle
        if self.mode == Mode.TAKING_OFF and phase == "hovering" and idle:
            self._set_mode(Mode.HOVER, "airborne: choose a mode")
        elif self.mode == Mode.FLY_PATH and phase == "hovering" and idle:
            self.paths_flown += 1
            self._set_mode(Mode.HOVER, "path flown")
        elif self.mode in (Mode.LANDING, Mode.EMERGENCY) and phase == "landed":
            self._set_mode(Mode.LANDED, "landed")
        elif self.mode in AIRBORNE_MODES and phase == "landed":
            self._set_mode(Mode.LANDED, "fleet landed")
        if self._awaiting_formation and phase == "formation" and idle:
            self._awaiting_formation = False
            self.formations_reached += 1
            self._note("formation reached")

    def _track_hand(self, pose: HandPose | None, fired: list[Command]) -> None:
        if pose is not None:
            self._last_hand_s, self._hand_lost = self._t_s, False
            return
        if (
            self._hand_lost
            or self._t_s - self._last_hand_s + _EPS_S < self.cfg.gestures.hand_lost_s
        ):
            return
        self._hand_lost = True
        if self.mode in AIRBORNE_MODES:
            fired.extend(self._hold_in_place())

    def _failsafe_left_s(self) -> float | None:
        """Seconds until the failsafe lands the swarm; None while the operator is there."""
        if not self._hand_lost or self.mode not in _FAILSAFE_MODES:
            return None
        seen_s = max(self._last_hand_s, self._last_operator_s)
        return self.cfg.session.hand_lost_land_s - (self._t_s - seen_s)

    def _lost_what(self) -> str:
        return "hand lost" if self.camera_ok else "camera lost"

    def _failsafe(self, fired: list[Command]) -> None:
        """Land once the operator has been gone for ``session.hand_lost_land_s``."""
        left_s = self._failsafe_left_s()
        if left_s is None or left_s > _EPS_S:
            return
        after_s = self.cfg.session.hand_lost_land_s
        text = f"{self._lost_what()} for {after_s:g} s: failsafe landing"
        self.notice = Notice(self._t_s, "failsafe", "land", text)
        log.warning("session: %s", text)
        fired.extend(self._execute("land", "safety"))

    def _hold_in_place(self) -> list[Command]:
        ended = self.mode == Mode.DRAW and self._lift_pen()
        self._end_figure_stroke()
        self._stop_hand_input()
        fired = self._assist_stroke("hand") if ended else []
        if self.mode == Mode.FLY_PATH:
            self.mode = Mode.HOVER  # the fewest bindings; DRAW would read "five" as clear
        if _phase(self.fleet) not in _MOVING_PHASES or not self._try_hover():
            return fired
        return [*fired, self._emit("hover", "safety")]

    def _try_hover(self) -> bool:
        """``fleet.hover()``; False, with an event line and a log warning, when it is refused."""
        try:
            self.fleet.hover()
        except FlightError as exc:
            self._note(f"hover refused: {exc}")
            log.warning("hover refused by the fleet: %s", exc)
            return False
        return True

    def _set_mode(self, mode: Mode, note: str) -> None:
        """A mode change the fleet caused: a gesture held across it must be shown anew."""
        self.mode = mode
        self._hold_used = True
        self._note(note)
        log.info("session: %s -> mode %s", note, mode)

    def _emit(self, name: str, source: str) -> Command:
        command = Command(self._t_s, name, source, self.mode)
        self.commands.append(command)
        self.commands_total += 1
        self._note(f"{name} ({source})")
        log.info("session command %s from %s, mode %s", name, source, self.mode)
        return command

    def _note(self, text: str) -> None:
        """An event line for the operator screen, stamped with the session time."""
        self.events.append(f"{self._t_s:.1f} s {text}")

    def _refuse(self, command: str, reason: str) -> None:
        """``command`` was refused: go to the safe mode and tell the operator why, and where."""
        self._to_safe_mode()
        text = f"{command} refused: {reason}; now in {self.mode} mode"
        self.refusals += 1
        self.notice = Notice(self._t_s, "refused", command, text)
        self._note(text)
        log.warning("session: %s", text)

    def _to_safe_mode(self) -> None:
        """Stop hand input and any motion; take the safe mode of the fleet's phase.

        The gesture being held is spent, so it cannot fire again in the new mode.
        """
        self._stop_hand_input()
        self._hold_used = True
        self._awaiting_formation = False
        phase = _phase(self.fleet)
        if phase in _MOVING_PHASES:
            self._try_hover()
            phase = _phase(self.fleet)
        self.mode = _SAFE_MODES.get(phase, Mode.HOVER)

    def _ignore(self, command: str, text: str) -> None:
        """``command`` cannot be done now; nothing changed."""
        self.notice = Notice(self._t_s, "ignored", command, text)
        self._note(text)

    # -- commands -------------------------------------------------------------------------

    def _execute(self, command: str, source: str) -> list[Command]:
        actions: dict[str, Callable[[], Mode | None]] = {
            "take_off": self._take_off,
            "land": self._land,
            "draw_mode": lambda: Mode.DRAW,
            "formation_mode": self._formation_mode,
            "back": self._back,
            "pen_down": self._pen_down,
            "pen_up": self._pen_up,
            "erase": self._erase,
            "clear_path": self._clear,
            "fly_path": self._fly,
            "follow": self._follow,
            "freeze": self._freeze,
            "accept_shape": self._accept_shape,
            "keep_stroke": self._keep_stroke,
            "draw_figure": self._draw_figure,
            "fly_figure": self._fly_figure,
            "discard_figure": self._discard_figure,
        }
        action = actions.get(command) or (lambda: self._choose_shape(Shape(command)))
        before = self.commands_total
        try:
            mode = action()
        except (FlightError, InputDataError) as exc:
            self._follow_ups.clear()
            self._refuse(command, str(exc))
            return self._since(before)
        if mode is not None:
            self.mode = mode
            self._emit(command, source)
        while self._follow_ups:
            self._follow_ups.pop(0)()
        self._settle_suggestion()
        return self._since(before)

    def _since(self, before: int) -> list[Command]:
        """The commands executed since :attr:`commands_total` was ``before``, in order."""
        n = self.commands_total - before
        return list(self.commands)[-n:] if n > 0 else []

    def _take_off(self) -> Mode:
        self.fleet.take_off()
        return Mode.TAKING_OFF

    def _land(self) -> Mode:
        self._stop_hand_input()
        self.fleet.land()
        return Mode.LANDING

    def _back(self) -> Mode:
        self._stop_hand_input()
        if _phase(self.fleet) in _MOVING_PHASES:
            self.fleet.hover()
        return Mode.HOVER

    def _stop_hand_input(self) -> None:
        """Lift the pen, drop a figure being drawn and stop following the hand."""
        self._lift_pen()
        self._figure_stroke = None
        self.following = False

    def _lift_pen(self) -> bool:
        """Lift the pen; True when that ended a stroke with samples."""
        ended = self.pen_is_down and self.path.pen_up()
        self.pen_is_down = self.erasing = False
        return ended

    def _pen_down(self) -> Mode:
        if self.path_from_mouse:
            self.path.clear()
            self.path_from_mouse = False
        self.path.pen_down()
        self.pen_is_down = True
        self._still.start()
        return Mode.DRAW

    def _pen_up(self) -> Mode:
        if self._lift_pen():
            self._follow_ups.append(lambda: self._assist_stroke("hand"))
        return Mode.DRAW

    def _erase(self) -> Mode:
        self._lift_pen()
        self.erasing = True
        return Mode.DRAW

    def _clear(self) -> Mode:
        self._lift_pen()
        self.path.clear()
        self.processed_path = None
        return self.mode

    def _fly(self) -> Mode | None:
        if self._lift_pen():
            self._assist_stroke("hand", offer=False)
        if len(self.path) < 2:
            self._ignore("fly_path", "nothing to fly: draw a path first")
            return None
        path = self._process(self.path)
        self.fleet.follow_path(
            path,
            shape=Shape(self.cfg.session.path_shape),
            spacing_m=self.cfg.swarm.spacing_m,
            rotation_rad=self.cfg.session.path_rotation_rad,
        )
        self.processed_path = path
        return Mode.FLY_PATH

    def _process(self, drawn: DrawnPath) -> TimedPath:
        """The timed path the swarm flies for ``drawn`` (its fitted shapes flown as they are)."""
        t_s, points_px, palm_px = drawn.to_arrays()
        palm = palm_px if self.cfg.session.draw_depth else None
        method = self.cfg.trajectory.mouse_method if self.path_from_mouse else None
        return process_path(
            t_s,
            points_px,
            palm,
            self.cfg,
            method,
            stroke_starts=drawn.stroke_starts,
            exact_starts=drawn.exact_starts,
        )

    # -- shape assist ---------------------------------------------------------------------

    @property
    def suggestion(self) -> ShapeSuggestion | None:
        """The shape suggested for a stroke, while it still applies: the path unchanged since,
        and the session in drawing mode."""
        s = self._suggestion
        if s is None or s.revision != self.path.revision or self.mode != Mode.DRAW:
            return None
        return s

    def _settle_suggestion(self) -> None:
        """Drop a suggestion that no longer applies: the stroke stays as drawn."""
        s = self._suggestion
        if s is not None and self.suggestion is None:
            self._suggestion = None
            self._note(f"{s.shape.label} not taken: stroke kept as drawn")

    def _assist_stroke(self, source: str, offer: bool = True) -> list[Command]:
        """Fit the stroke that just ended (the last one); suggest it or put it in by the
        configuration. ``offer=False``: only put it in (automatic), never ask."""
        assist = self.cfg.trajectory.shape_assist
        if assist == "off" or (assist == "suggest" and not offer) or self.path.is_empty:
            return []
        if self.path.revision == self._assisted_at:
            return []
        self._assisted_at = self.path.revision
        index = len(self.path.strokes) - 1
        _, points_px, _ = self.path.stroke_arrays(index)
        shape = None if self.path.shapes[index] else fit_shape(points_px, self.cfg)
        if shape is None or shape.changes_nothing:
            return []
        if assist == "automatic":
            self._put_in(index, shape)
            self._assisted_at = self.path.revision
            return [self._emit("accept_shape", "assist")]
        preview = self._preview(index, shape)
        self._suggestion = ShapeSuggestion(shape, index, self.path.revision, source, preview)
        accept = self.gesture_map.gesture_for(Mode.DRAW, "accept_shape")
        keep = self.gesture_map.gesture_for(Mode.DRAW, "keep_stroke")
        self._note(f"{shape.label} suggested: {accept} takes it, {keep} keeps the stroke")
        return []

    def _preview(self, index: int, shape: FittedShape) -> FloatArray | None:
        """The processed path with ``shape`` in place of stroke ``index`` (None if refused)."""
        drawn = copy.deepcopy(self.path)
        try:
            drawn.replace_stroke(index, shape.points_px, str(shape.kind))
            return self._process(drawn).points_m
        except InputDataError:
            return None

    def _put_in(self, index: int, shape: FittedShape) -> None:
        self.path.replace_stroke(index, shape.points_px, str(shape.kind))
        self._note(f"{shape.label} put in place of the stroke")

    def _answer(self, command: str) -> ShapeSuggestion | None:
        """Take the suggestion for an answer, or None (an ``ignored`` notice) when there is none.

        A mouse stroke is flown once answered, as a mouse path always is.
        """
        s = self.suggestion
        if s is None:
            self._ignore(command, f"{command}: no shape suggested; end a stroke first")
            return None
        self._suggestion = None
        if s.source == "mouse":
            self._follow_ups.append(lambda: self._execute("fly_path", "mouse"))
        return s

    def _accept_shape(self) -> Mode | None:
        s = self._answer("accept_shape")
        if s is None:
            return None
        self._put_in(s.stroke, s.shape)
        return Mode.DRAW

    def _keep_stroke(self) -> Mode | None:
        s = self._answer("keep_stroke")
        if s is None:
            return None
        self._note(f"{s.shape.label} not taken: stroke kept as drawn")
        return Mode.DRAW

    # -- formation ------------------------------------------------------------------------

    @property
    def figure(self) -> FigureOffer | None:
        """The figure drawn in formation mode and not answered yet (module docstring)."""
        return self._figure if self.mode == Mode.FORMATION else None

    def _draw_figure(self) -> Mode:
        """The hand's figure pen: the index tip draws a figure until the hand shows another
        gesture (:meth:`_draw_figure_stroke`); a figure on offer is replaced."""
        self._figure, self._figure_stroke = None, []
        return Mode.FORMATION

    def _draw_figure_stroke(self, gesture: Gesture, pose: HandPose) -> None:
        """A frame of the figure pen: the tip is drawn while the hand shows the pen (raw and
        stabilized); once the stabilized gesture is another, the figure is ended and offered.
        A raw flicker only skips the frame: it does not end the figure; nor does a tip that is
        not a number. A figure as long as a path may be (:data:`MAX_PATH_POINTS`) ends there."""
        pen = self.gesture_map.gesture_for(Mode.FORMATION, "draw_figure")
        stroke = self._figure_stroke
        assert stroke is not None  # called only while the figure pen is down
        if gesture != pen:
            self._end_figure_stroke()
            return
        x, y = (float(v) for v in self._on_screen(pose.index_tip_px))
        if not self._shows(gesture, pen) or not math.isfinite(x + y):
            return  # a raw flicker, or a tip the landmarks did not give: skip the frame
        if not stroke or math.hypot(x - stroke[-1][0], y - stroke[-1][1]) >= FIGURE_STEP_PX:
            stroke.append([x, y])
        if len(stroke) >= MAX_PATH_POINTS:  # as long as a path may be: offered as it is
            self._end_figure_stroke()

    def _end_figure_stroke(self) -> None:
        """End the figure the hand is drawing, if any, and offer it."""
        stroke, self._figure_stroke = self._figure_stroke, None
        if stroke is not None and self.mode == Mode.FORMATION:
            self._offer_figure(np.array(stroke, dtype=float).reshape(-1, 2), "hand")

    def _offer_figure(self, points_px: FloatArray, source: str) -> None:
        positions = np.asarray(self.fleet.state.positions_m, dtype=float)
        depth_m = (
            float(positions[:, 1].mean()) if self.formation is None else self.formation.center_m[1]
        )
        try:
            mapper = self._formation_mapper()
            self._figure = offer_figure(points_px, self.cfg, mapper, depth_m, source)
        except InputDataError as exc:
            self._figure = None
            self._ignore("figure", f"figure not taken: {exc}")
            return
        fly = self.gesture_map.gesture_for(Mode.FORMATION, "fly_figure")
        by_hand = "" if fly is None else f"{fly} or "
        self._note(f"{self._figure.label}: {by_hand}A flies it, K or a named shape discards it")

    def _fly_figure(self) -> Mode:
        """Only while a figure is on offer (:meth:`_available`, :meth:`request`)."""
        offer = self.figure
        assert offer is not None
        self._figure = None
        self.shape, self.following = offer.figure, False
        pose = FormationPose(offer.center_m, offer.spacing_m, 0.0)
        self.formation = self._formation_mapper().clamp(pose, offer.figure)
        self._go_to_formation(self.formation)
        return Mode.FORMATION

    def _discard_figure(self) -> Mode:
        self._figure = None
        return Mode.FORMATION

    def _suggestion_snapshot(self) -> dict[str, Any] | None:
        """``path.suggestion``: the shape suggested for a stroke, or the figure on offer."""
        if self.suggestion is not None:
            return self.suggestion.as_dict()
        return None if self.figure is None else self.figure.as_dict()

    def _formation_mapper(self) -> HandFormationMapper:
        if self._mapper is None:
            n = int(np.asarray(self.fleet.state.positions_m).shape[0])
            self._mapper = HandFormationMapper(self.cfg, n)
            self._mapper.check()
        return self._mapper

    def _shape(self) -> Layout:
        return self.shape or Shape.LINE

    def _formation_mode(self) -> Mode:
        state = self.fleet.state
        airborne = np.asarray(state.airborne, dtype=bool)
        positions = np.asarray(state.positions_m, dtype=float)
        center = positions[airborne].mean(axis=0) if airborne.any() else positions.mean(axis=0)
        s = self.cfg.session
        spacing = float(np.clip(self.cfg.swarm.spacing_m, s.min_spacing_m, s.max_spacing_m))
        mapper = self._formation_mapper()
        self.formation = mapper.clamp(FormationPose(center, spacing, 0.0), self._shape())
        mapper.reset(self.formation, self._t_s)
        self.following = False
        self._figure = self._figure_stroke = None  # an offer from an earlier visit is stale
        return Mode.FORMATION

    def _choose_shape(self, shape: Shape) -> Mode:
        self.shape, self.following = shape, False
        self._figure = None  # the operator chose another formation
        pose = self.formation or FormationPose(np.zeros(3), self.cfg.swarm.spacing_m, 0.0)
        self.formation = self._formation_mapper().clamp(pose, shape)
        self._go_to_formation(self.formation)
        return Mode.FORMATION

    def _go_to_formation(self, pose: FormationPose) -> None:
        self.fleet.go_to_formation(self._shape(), pose.center_m, pose.spacing_m, pose.rotation_rad)
        self._awaiting_formation = True

    def _follow(self) -> Mode:
        mapper = self._formation_mapper()
        if self.formation is not None:
            mapper.reset(self.formation, self._t_s)
        if self.shape is None or _phase(self.fleet) != "formation":
            self.shape = self._shape()
            self.formation = mapper.clamp(
                self.formation or mapper.pose or _origin(self.cfg), self.shape
            )
            self._go_to_formation(self.formation)
        self.following = True
        return Mode.FORMATION

    def _freeze(self) -> Mode:
        self.following = False
        return Mode.FORMATION

    def _send_formation(self, pose: FormationPose) -> None:
        self.formation = pose
        try:
            if _phase(self.fleet) == "formation":
                self.fleet.set_formation_pose(pose.center_m, pose.spacing_m, pose.rotation_rad)
            else:
                self._go_to_formation(pose)
        except (FlightError, InputDataError) as exc:
            self._refuse("follow", str(exc))

    # -- operator actions -----------------------------------------------------------------

    def request(self, action: str) -> list[Command]:
        """A button or key: ``take_off``, ``land``, ``emergency_land``, ``clear_path``, or an
        answer to a shape suggestion, ``accept_shape`` or ``keep_stroke``."""
        self._last_operator_s = self._t_s
        if action == "emergency_land":
            return self._emergency()
        allowed = {
            "take_off": self.mode == Mode.LANDED,
            "land": self.mode in AIRBORNE_MODES or self.mode == Mode.TAKING_OFF,
            "clear_path": True,
            "accept_shape": True,
            "keep_stroke": True,
        }
        if action not in allowed:
            raise InputDataError(
                f"unknown operator action {action!r}: use take_off, land, emergency_land, "
                "clear_path, accept_shape, keep_stroke or mouse_path"
            )
        if not allowed[action]:
            self._ignore(action, f"{action} not possible in {self.mode} mode")
            return []
        if self.figure is not None:  # the same keys and buttons answer a figure
            action = {"accept_shape": "fly_figure", "keep_stroke": "discard_figure"}.get(
                action, action
            )
        return self._execute(action, "operator")

    def ignore_request(self, command: str, text: str) -> None:
        """An operator request the run loop cannot do now (e.g. ``calibrate`` while airborne):
        shown as an ``ignored`` notice with ``text``; nothing changes."""
        self._last_operator_s = self._t_s
        self._ignore(command, text)

    def inform(self, command: str, text: str) -> None:
        """Tell the operator how an operator request ended (e.g. a calibration): an ``info``
        notice and an event line."""
        self.notice = Notice(self._t_s, "info", command, text)
        self._note(text)

    def _emergency(self) -> list[Command]:
        self._stop_hand_input()
        self._hold_used = True
        try:
            self.fleet.emergency_land()
        except FlightError as exc:  # a fleet on the bus whose flight process is gone
            self._refuse("emergency_land", str(exc))
            return []
        self.mode = Mode.EMERGENCY
        return [self._emit("emergency_land", "operator")]

    def mouse_path(self, points: npt.ArrayLike) -> list[Command]:
        """Fly a path drawn with the mouse: ``(m, 3)`` rows of ``x_px, y_px, t_s`` on the screen.

        The paper's baseline input; it goes through the same processing as a drawn path.
        Points are clipped to the screen and kept only where time increases. With a shape
        suggested for it (``trajectory.shape_assist = "suggest"``) the session goes to drawing
        mode and flies it once the suggestion is answered.
        """
        try:
            p = np.asarray(points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputDataError(
                f"mouse_path points must be numbers in (m, 3) rows: {exc}"
            ) from None
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise InputDataError(
                f"mouse_path needs at least one finite (m, 3) row x_px, y_px, t_s; got {p.shape}"
            )
        self._last_operator_s = self._t_s
        if self.mode not in AIRBORNE_MODES:
            self._ignore("fly_path", "mouse path ignored: take off first")
            return []
        keep = np.concatenate([[True], p[1:, 2] > np.maximum.accumulate(p[:, 2])[:-1]])
        p = p[keep]
        if self.mode == Mode.FORMATION:
            self._offer_figure(self._on_screen(p[:, :2]), "mouse")
            return []
        self._stop_hand_input()
        self.path.clear()
        self.path_from_mouse = True
        self.path.pen_down()
        xy = self._on_screen(p[:, :2])
        for (x, y), t in zip(xy, p[:, 2], strict=True):
            self.path.append(float(x), float(y), float(t))
        self.path.pen_up()
        self._settle_suggestion()
        before = self.commands_total
        self._assist_stroke("mouse")
        if self._suggestion is not None:
            self.mode = Mode.DRAW
            return self._since(before)
        self._execute("fly_path", "mouse")
        return self._since(before)

    def apply_action(self, action: dict[str, Any]) -> list[Command]:
        """An action message from the operator screen (contract ACTIONS); bad ones are logged."""
        kind = action.get("type") if isinstance(action, dict) else None
        try:
            if kind == "mouse_path":
                return self.mouse_path(action.get("points_px", []))
            if isinstance(kind, str):
                return self.request(kind)
            raise InputDataError(f"operator action without a type: {action!r}")
        except InputDataError as exc:
            self._note(f"bad action: {exc}")
            log.warning("ignored operator action: %s", exc)
            return []

    # -- the operator screen ----------------------------------------------------------------

    @property
    def pending(self) -> dict[str, Any] | None:
        """The command the held gesture is about to fire, with progress 0..1, or None."""
        return self._pending

    @property
    def hand_lost(self) -> bool:
        """True once no hand has been seen for ``gestures.hand_lost_s``."""
        return self._hand_lost

    def snapshot(
        self, camera: dict[str, Any] | None = None, warnings: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        """The state for the operator screen (the SNAPSHOT contract); ``camera`` from the runtime."""
        state = self.fleet.state
        positions = np.asarray(state.positions_m, dtype=float)
        airborne = np.asarray(state.airborne, dtype=bool)
        sep = float(state.min_separation_m)
        zone = self.cfg.zone
        return {
            "t_s": self._t_s,
            "mode": str(self.mode),
            "phase": str(state.phase),
            "camera": camera or _empty_camera(self.cfg),
            "gesture": self._gesture_snapshot(),
            "pending": self._pending,
            "path": {
                "strokes_px": [s.tolist() for s in self.path.strokes],
                "figure_px": list(self._figure_stroke or []),
                "shapes": self.path.shapes,
                "processed_m": []
                if self.processed_path is None
                else self.processed_path.points_m.tolist(),
                "suggestion": self._suggestion_snapshot(),
                "snap_grid_m": self.cfg.trajectory.snap_grid_m,
            },
            # numpy, not lists: the operator server sends these as binary (a list of 16 000
            # positions alone took longer to build than a control tick).
            "drones": {"positions_m": positions.copy(), "airborne": airborne.copy()},
            "targets_m": np.array(state.goals_m, dtype=float),
            "status": {
                "airborne": int(airborne.sum()),
                "n_drones": int(positions.shape[0]),
                "min_separation_m": sep if np.isfinite(sep) else None,
                "warnings": [*warnings, *self._warnings(positions, airborne, sep, state.withdrawn)],
            },
            "gesture_map": self.gesture_map.rows(),
            "zone": {"size_m": [zone.size_x_m, zone.size_y_m, zone.size_z_m]},
            "events": list(self.events),
            "notice": self._notice_snapshot(),
            "failsafe": self._failsafe_snapshot(),
        }

    def _notice_snapshot(self) -> dict[str, Any] | None:
        notice = self.notice
        if notice is None or self._t_s - notice.t_s > NOTICE_S:
            return None
        return notice.as_dict(self._t_s)

    def _failsafe_snapshot(self) -> dict[str, Any] | None:
        left_s = self._failsafe_left_s()
        if left_s is None:
            return None
        return {
            "reason": self._lost_what(),
            "land_in_s": round(max(left_s, 0.0), 1),
            "land_after_s": self.cfg.session.hand_lost_land_s,
        }

    def _gesture_snapshot(self) -> dict[str, Any]:
        stable, raw = self._stable, self._raw
        name = raw.gesture if raw is not None else (stable.gesture if stable else Gesture.NONE)
        conf = raw.confidence if raw is not None else (stable.confidence if stable else 0.0)
        return {
            "name": str(name),
            "confidence": float(conf),
            "stable": str(stable.gesture if stable else Gesture.NONE),
            "held_s": float(stable.held_s if stable else 0.0),
        }

    def _warnings(
        self,
        positions: FloatArray,
        airborne: npt.NDArray[np.bool_],
        sep: float,
        withdrawn: npt.NDArray[np.bool_] | None,
    ) -> list[str]:
        found = []
        link = getattr(self.fleet, "link_warning", None)  # a fleet on the bus: its flight process
        if link:
            found.append(link)
        if self._hand_lost and self.mode in AIRBORNE_MODES:
            found.append(self._lost_warning())
        lost = np.flatnonzero(withdrawn) if withdrawn is not None else np.zeros(0, dtype=int)
        if lost.size:
            named = ", ".join(str(i) for i in lost[:8]) + (", ..." if lost.size > 8 else "")
            found.append(f"drone(s) {named} lost: out of control, kept clear of as obstacles")
        outside = (
            int(outside_geofence(positions[airborne], self.cfg.zone).sum()) if airborne.any() else 0
        )
        if outside:
            found.append(f"geofence: {outside} drone(s) outside")
        if airborne.sum() >= 2 and sep < self.cfg.swarm.safety_distance_m:
            found.append(f"separation {sep:.2f} m below {self.cfg.swarm.safety_distance_m:.2f} m")
        return found

    def _lost_warning(self) -> str:
        """What is true with no hand: what the swarm does now, and when the failsafe lands it."""
        doing = _DOING.get(_phase(self.fleet), "swarm holding position")
        left_s = self._failsafe_left_s()
        countdown = "" if left_s is None else f"; landing in {max(left_s, 0.0):.0f} s"
        return f"{self._lost_what()}: {doing}{countdown}"


def _origin(cfg: Config) -> FormationPose:
    return FormationPose(np.array([0.0, 0.0, cfg.swarm.takeoff_height_m]), cfg.swarm.spacing_m, 0.0)


def _empty_camera(cfg: Config) -> dict[str, Any]:
    return {
        "width_px": cfg.screen.width_px,
        "height_px": cfg.screen.height_px,
        "image_jpeg_b64": None,
        "hands": [],
    }
