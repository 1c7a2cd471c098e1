"""What one tick of the run loop did, as plain data for its listeners (a recorder, a live view).

The run loop (:class:`swarmpaint.app.runtime.Runtime`) hands a :class:`TickRecord` to every
:class:`TickListener` at the end of each control period: the frames it consumed (exactly what
the pipeline saw, so that a replay can feed them again at the same ticks), the classifier's and
stabilizer's output per frame, the operator-screen actions it applied, every command outcome
(executed, refused, ignored) and the fleet state after the step. Listeners only read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from swarmpaint.perception.types import Frame
from swarmpaint.swarm.fleet import FleetState

OUTCOMES = ("executed", "refused", "ignored", "failsafe", "info")
"""``CommandOutcome.status`` values: the session's command list (executed) and notice kinds."""


@dataclass(frozen=True)
class GestureOutput:
    """The gesture stage on one frame: the classifier's verdict and the stabilizer's."""

    t_s: float
    """Frame time [s]."""
    gesture: str
    """The classifier's gesture (``none`` when rejected or no hand)."""
    confidence: float
    """The classifier's confidence 0..1 (0 without a hand)."""
    stable: str
    """The stabilizer's gesture: the one the session acts on."""
    held_s: float
    """How long the stable gesture has been held [s]."""
    hand: bool
    """True when the frame held a hand."""


@dataclass(frozen=True)
class CommandOutcome:
    """A session command and what became of it.

    ``executed`` commands are the session's command list; ``refused`` (the fleet or the path
    processing refused it), ``ignored`` (not possible in that mode), ``failsafe`` and ``info``
    come from the session's notices, with their one-line ``reason``.
    """

    t_s: float
    """Session time [s]."""
    name: str
    """The command, e.g. ``take_off``, ``fly_path``, ``triangle``."""
    source: str
    """``gesture``, ``operator``, ``mouse``, ``safety``, ``assist``; ``session`` for notices."""
    mode: str
    """The session mode after it."""
    status: str
    """One of :data:`OUTCOMES`."""
    reason: str | None = None
    """Why it was refused or ignored (the notice's text); None when executed."""

    @property
    def accepted(self) -> bool:
        """True for an executed command."""
        return self.status == "executed"


@dataclass(frozen=True)
class TickRecord:
    """One control period of the run loop (see the module docstring)."""

    t_s: float
    """Loop time of the tick [s]."""
    frames: tuple[Frame, ...]
    """Frames consumed in this tick, oldest first (their images are not part of the record)."""
    gestures: tuple[GestureOutput, ...]
    """One per frame that reached the gesture stage (not while calibrating or dropped)."""
    actions: tuple[dict[str, Any], ...]
    """Operator-screen actions applied in this tick, in order."""
    outcomes: tuple[CommandOutcome, ...]
    """Commands executed and notices raised in this tick."""
    state: FleetState
    """The fleet after this tick's step."""
    mode: str
    """The session mode at the end of the tick."""


class TickListener(Protocol):
    """Something that takes every tick of a run (a recorder, a live view)."""

    def on_tick(self, tick: TickRecord) -> None:
        """Take one tick; must not modify it."""
        ...
