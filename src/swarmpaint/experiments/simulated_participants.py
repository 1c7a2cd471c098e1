"""Simulated study participants: a seeded person who does a study's trials through the real pipeline.

Issue 11's headless study (paper IV). A :class:`Person` is one seeded variation of the tracing
model of :mod:`swarmpaint.experiments.tracing_model`: the hand's drift, tremor and speed, and
the mouse's drift and speed, each scaled by a log-normal factor per person (drift and tremor
25-30 %, speed 15 %), plus how precisely and how fast the person places a formation. A
:class:`SimulatedParticipant` watches the study's snapshot block and acts as a person at the
operator screen would:

- ``ready``: presses Start trial (``study_next``);
- tracing by hand: synthetic hand frames (:func:`swarmpaint.gestures.synthetic.pose_landmarks`,
  one hand per person, as the demo recording is made) go through the real classifier,
  stabilizer and session: ``one`` for drawing mode, ``two`` to release, ``one`` with the index
  tip on the simulated trace (dropped frames and lost tracking as the model draws them), ``two``
  for pen up, ``okay`` to fly, and an open hand while the swarm flies. Hand frames and not pen
  points, so the trial also meets the gesture holds, the stabilizer and hand loss, as a person;
  a trial costs the simulator's time for the flight, which dominates anyway;
- tracing with the mouse: the tracing model's mouse trace, sent as the page's ``mouse_path``
  once the time it takes to draw it has passed;
- targeting: ``rock`` (formation mode), the item's formation gesture, ``five`` to follow the
  hand, a smooth move of the hand to the pose that puts the formation on the targets (plus the
  person's aiming error), a hold while the drones settle, the hand lowered out of view (:data:`LOWER_S`) and a
  thumbs up;
- ``questionnaire``: seeded plausible answers on the questionnaire's own scales; the hand
  conditions get a higher physical demand than the mouse, as in the paper (Fig. 10).

Only the built-in patterns can be traced (the tracing model draws those); a study with path
files needs real participants.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError
from swarmpaint.experiments.tracing_model import (
    MOUSE_MODEL,
    HandModel,
    TraceShape,
    simulate_trace,
)
from swarmpaint.gestures.pose import hand_pose
from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Frame, Handedness, HandObservation
from swarmpaint.study.studyfile import PATTERNS, Study
from swarmpaint.swarm.formations import formation_slots
from swarmpaint.trajectory.processing import world_to_screen

FloatArray = npt.NDArray[np.float64]

FPS = 30.0
PALM_PX = 100.0
"""Palm size of the simulated hand while drawing [px]."""
MAX_PINCH = 0.35
"""Largest pinch the hand makes while following (more reads as ``okay``)."""
START_PAUSE_S = 0.5
"""Time before the participant presses Start trial [s]."""
READ_SUGGESTION_S = 1.0
"""With shape assist suggesting, the time a person takes to read the suggestion and take it [s]."""
ATTEMPT_PACE_SIGMA = 0.1
"""One person's drawing time varies this much from attempt to attempt (log-normal sigma)."""
LOWER_S = 0.4
"""Targeting: the hand is out of view this long before the thumbs up [s] (people drop the arm
between placing the formation and signalling that they are done)."""


@dataclass(frozen=True)
class Person:
    """One simulated participant's ways (module docstring)."""

    seed: int
    hand_seed: int
    """``pose_landmarks`` person: the shape of the hand."""
    hand: HandModel
    mouse: HandModel
    aim_m: float
    """Standard deviation of where the person puts the formation centre, per axis [m]."""
    aim_rad: float
    """Standard deviation of the formation's rotation as placed [rad]."""
    aim_spacing_m: float
    """Standard deviation of the spacing as placed [m]."""
    move_s: float
    """Time to move the formation from the centre onto the targets [s]."""
    settle_s: float
    """Time the hand is held still while the drones settle on the targets [s]."""
    workload: float
    """Offset of the person's workload ratings (fraction of the scale)."""


def _attempt_pace(model: HandModel, rng: np.random.Generator) -> HandModel:
    """``model`` drawing this attempt faster or slower (log-normal, :data:`ATTEMPT_PACE_SIGMA`)."""
    pace = float(np.exp(rng.normal(0.0, ATTEMPT_PACE_SIGMA)))
    times = tuple(t * pace for t in model.draw_time_s)
    return dataclasses.replace(model, draw_time_s=times)  # type: ignore[arg-type]


def make_person(seed: int, order_index: int) -> Person:
    """The person of ``order_index`` in a simulated study seeded ``seed``."""
    rng = np.random.default_rng([seed, order_index])

    def factor(sigma: float) -> float:
        return float(np.exp(rng.normal(0.0, sigma)))

    speed = factor(0.15)
    hand = HandModel(
        drift_px=HandModel.drift_px * factor(0.25),
        tremor_px=HandModel.tremor_px * factor(0.3),
        draw_time_s=tuple(t * speed for t in HandModel.draw_time_s),  # type: ignore[arg-type]
    )
    mouse_speed = factor(0.15)
    mouse = dataclasses.replace(
        MOUSE_MODEL,
        drift_px=MOUSE_MODEL.drift_px * factor(0.2),
        draw_time_s=tuple(t * mouse_speed for t in MOUSE_MODEL.draw_time_s),  # type: ignore[arg-type]
    )
    return Person(
        seed,
        int(rng.integers(0, 10_000)),
        hand,
        mouse,
        aim_m=0.04 * factor(0.3),
        aim_rad=0.06 * factor(0.3),
        aim_spacing_m=0.03 * factor(0.3),
        move_s=2.5 * factor(0.2),
        settle_s=3.0 * factor(0.2),
        workload=float(rng.normal(0.0, 0.08)),
    )


def check_simulable(study: Study) -> None:
    """ConfigError when a simulated participant cannot do ``study`` (path-file items)."""
    for task in study.tasks:
        if task.kind == "tracing":
            for item in task.items:
                if item not in PATTERNS:
                    raise ConfigError(
                        f"simulated participants trace the built-in patterns only, not {item!r}: "
                        "run this study with real participants (without --simulate)"
                    )


@dataclass(frozen=True)
class _Pose:
    gesture: Gesture | None
    palm_px: tuple[float, float] = (320.0, 240.0)
    palm_size_px: float = PALM_PX
    roll_rad: float = 0.0
    pinch: float = 0.0
    tip_px: tuple[float, float] | None = None


class SimulatedParticipant:
    """A :class:`Person` doing a study: a frame feed for the run loop and a source of page actions.

    Call :meth:`observe` after every tick with the snapshot's ``study`` block; :meth:`poll` gives
    the hand frames due (the run loop's frame feed) and :meth:`actions` the page actions due.
    ``answer``: fill the questionnaires too (else the page's participant answers them).
    """

    def __init__(self, person: Person, cfg: Config, answer: bool = True) -> None:
        self.person = person
        self.cfg = cfg
        self.answer = answer
        self._frames: deque[Frame] = deque()
        self._actions: list[tuple[float, dict[str, Any]]] = []
        self._t_s = 0.0
        self._seen: set[tuple[str, int | None]] = set()
        self._idle: _Pose | None = None
        self._idle_t_s = 0.0
        self._landmarks: dict[tuple[Gesture, float, float, float], FloatArray] = {}
        self._pinch_curve: tuple[FloatArray, FloatArray] | None = None

    # -- the run loop's side -----------------------------------------------------------------

    @property
    def exhausted(self) -> bool:
        """Never: the participant is there until the study ends."""
        return False

    def poll(self, t_s: float) -> list[Frame]:
        """Hand frames stamped up to ``t_s``, oldest first."""
        out: list[Frame] = []
        while self._frames and self._frames[0].timestamp_s <= t_s + 1e-9:
            out.append(self._frames.popleft())
        if not out and not self._frames and self._idle is not None:
            while self._idle_t_s <= t_s + 1e-9:
                out.append(self._frame(self._idle, self._idle_t_s))
                self._idle_t_s += 1.0 / FPS
        return out

    def actions(self) -> list[dict[str, Any]]:
        """Page actions due by the latest observed time."""
        due = [a for t, a in self._actions if t <= self._t_s + 1e-9]
        self._actions = [(t, a) for t, a in self._actions if t > self._t_s + 1e-9]
        return due

    def observe(self, t_s: float, study: dict[str, Any]) -> None:
        """React to the study's state at loop time ``t_s`` (module docstring)."""
        self._t_s = t_s
        state, trial = study["state"], study["trial"]
        if state != "running":
            self._idle = None
        key = (state, trial)
        if key in self._seen:
            return
        self._seen.add(key)
        if state == "ready":
            self._act(t_s + START_PAUSE_S, {"type": "study_next"})
        elif state == "running":
            self._start(t_s, study)
        elif state == "questionnaire" and self.answer and study["questionnaire"] is not None:
            answers = questionnaire_answers(
                study["questionnaire"], study["input"], self.person, self._rng(trial, 99)
            )
            self._act(
                t_s + 2.0,
                {"type": "study_answers", "condition": study["condition"], "answers": answers},
            )

    def _act(self, t_s: float, action: dict[str, Any]) -> None:
        self._actions.append((t_s, action))

    @property
    def _asked_to_take_shapes(self) -> bool:
        """Shape assist suggests: this person takes the fitted shape of every stroke."""
        return self.cfg.trajectory.shape_assist == "suggest"

    def _rng(self, trial: int | None, salt: int) -> np.random.Generator:
        return np.random.default_rng([self.person.seed, self.person.hand_seed, trial or 0, salt])

    def _start(self, t_s: float, study: dict[str, Any]) -> None:
        rng = self._rng(study["trial"], 1)
        t0 = t_s + 0.3
        if study["task"] == "targeting":
            self._schedule(self._targeting(study, rng), t0)
        elif study["input"] == "mouse":
            mouse = _attempt_pace(self.person.mouse, rng)
            trace = simulate_trace(TraceShape(study["item"]), self.cfg, rng, mouse)
            points = np.column_stack([trace.points_px, trace.t_s - trace.t_s[0]])
            released_s = t0 + float(trace.t_s[-1] - trace.t_s[0])
            self._act(released_s, {"type": "mouse_path", "points_px": points.tolist()})
            if self._asked_to_take_shapes:  # Fly shape on the suggestion (none: refused, no harm)
                self._act(released_s + READ_SUGGESTION_S, {"type": "accept_shape"})
        else:
            self._tracing_by_hand(study, rng, t0)

    # -- the hand ----------------------------------------------------------------------------

    def _gesture(self, field_name: str) -> Gesture:
        return Gesture(getattr(self.cfg.session, field_name))

    def _tracing_by_hand(self, study: dict[str, Any], rng: np.random.Generator, t0: float) -> None:
        hand = _attempt_pace(self.person.hand, rng)
        trace = simulate_trace(TraceShape(study["item"]), self.cfg, rng, hand)
        first, last = tuple(trace.points_px[0]), tuple(trace.points_px[-1])
        pen, up = self._gesture("draw_pen_down"), self._gesture("draw_pen_up")
        lead = [
            (_Pose(self._gesture("hover_draw"), tip_px=first), 1.0),
            (_Pose(up, tip_px=first), 0.6),
            (_Pose(pen, tip_px=first), 0.4),
        ]
        t = self._schedule(lead, t0)
        times = trace.t_s - trace.t_s[0] + t
        for ts, p in zip(times, trace.points_px, strict=True):
            self._frames.append(
                self._frame(_Pose(pen, tip_px=(float(p[0]), float(p[1]))), float(ts))
            )
        take = [(_Pose(self._gesture("draw_accept_shape"), tip_px=last), READ_SUGGESTION_S)]
        tail = [
            (_Pose(pen, tip_px=last), 0.2),
            (_Pose(up, tip_px=last), 0.6),
            *(take if self._asked_to_take_shapes else []),
            (_Pose(self._gesture("draw_fly"), tip_px=last), 1.0),
        ]
        end = self._schedule(tail, float(times[-1]) + 1.0 / FPS)
        self._idle = _Pose(Gesture.FIVE, tip_px=last)
        self._idle_t_s = end

    def _targeting(
        self, study: dict[str, Any], rng: np.random.Generator
    ) -> list[tuple[_Pose, float]]:
        targets = np.asarray(study["targets_m"], dtype=np.float64)
        center, spacing, rotation = fit_formation(
            study["item"], targets, self.cfg.session.max_rotation_rad
        )
        p = self.person
        aim = center[:2] + rng.normal(0.0, p.aim_m, 2)
        rotation += float(rng.normal(0.0, p.aim_rad))
        spacing += float(rng.normal(0.0, p.aim_spacing_m))
        height = self.cfg.swarm.takeoff_height_m
        px, palm = world_to_screen(
            np.array([[aim[0], aim[1], height]]), self.cfg.screen, self.cfg.zone
        )
        goal = _Pose(
            Gesture.FIVE,
            (float(px[0, 0]), float(px[0, 1])),
            float(palm[0]),
            -rotation,
            self._pinch_for(spacing),
        )
        follow = self._gesture("formation_follow")
        start_px, start_palm = world_to_screen(
            np.array([[0.0, 0.0, height]]), self.cfg.screen, self.cfg.zone
        )
        start = _Pose(
            follow,
            (float(start_px[0, 0]), float(start_px[0, 1])),
            float(start_palm[0]),
            0.0,
            goal.pinch,
        )
        script = [
            (_Pose(self._gesture("hover_formation")), 1.0),
            (_Pose(self._gesture(f"formation_{study['item']}")), 1.2),
            (start, 1.0),
        ]
        steps = max(2, round(p.move_s * FPS))
        for k in range(1, steps + 1):
            script.append((_blend(start, goal, k / steps), 1.0 / FPS))
        done = _Pose(self._gesture("formation_back"), goal.palm_px, goal.palm_size_px)
        script += [(goal, p.settle_s), (_Pose(None), LOWER_S), (done, 0.9)]
        return script

    def _schedule(self, script: list[tuple[_Pose, float]], t0: float) -> float:
        """Frames of ``(pose, duration_s)`` segments from ``t0``; returns the time after them."""
        t = t0
        for pose, duration_s in script:
            for _ in range(max(1, round(duration_s * FPS))):
                self._frames.append(self._frame(pose, t))
                t += 1.0 / FPS
        return t

    def _frame(self, pose: _Pose, t_s: float) -> Frame:
        if pose.gesture is None:
            return Frame(t_s)
        w, h = self.cfg.screen.width_px, self.cfg.screen.height_px
        key = (
            pose.gesture,
            round(pose.palm_size_px, 1),
            round(pose.roll_rad, 3),
            round(pose.pinch, 3),
        )
        base = self._landmarks.get(key)
        if base is None:
            base = pose_landmarks(
                pose.gesture,
                (w / 2, h / 2),
                key[1],
                key[2],
                key[3],
                (w, h),
                Handedness.RIGHT,
                self.person.hand_seed,
            )
            self._landmarks[key] = base
        anchor = np.array(pose.tip_px) if pose.tip_px is not None else np.array(pose.palm_px)
        here = base[8, :2] if pose.tip_px is not None else np.array([0.5, 0.5])
        shift = anchor / [w, h] - here
        lm = base + np.array([shift[0], shift[1], 0.0])
        return Frame(t_s, (HandObservation(lm, Handedness.RIGHT, w, h, t_s),))

    def _pinch_for(self, spacing_m: float) -> float:
        """The pinch that makes the mapper give ``spacing_m`` (within what this hand can do)."""
        if self._pinch_curve is None:
            pinches = np.linspace(0.0, MAX_PINCH, 8)
            w, h = self.cfg.screen.width_px, self.cfg.screen.height_px
            ratios = np.array(
                [
                    hand_pose(
                        HandObservation(
                            pose_landmarks(
                                Gesture.FIVE,
                                (w / 2, h / 2),
                                PALM_PX,
                                0.0,
                                float(p),
                                (w, h),
                                Handedness.RIGHT,
                                self.person.hand_seed,
                            ),
                            Handedness.RIGHT,
                            w,
                            h,
                            0.0,
                        ),
                        w,
                        h,
                    ).thumb_index_ratio
                    for p in pinches
                ]
            )
            self._pinch_curve = (ratios[::-1], pinches[::-1])
        s = self.cfg.session
        ratio = s.pinch_min_ratio + (spacing_m - s.min_spacing_m) / (
            s.max_spacing_m - s.min_spacing_m
        ) * (s.pinch_max_ratio - s.pinch_min_ratio)
        ratios, pinches = self._pinch_curve
        return float(np.interp(ratio, ratios, pinches))


def _blend(a: _Pose, b: _Pose, u: float) -> _Pose:
    """Pose between ``a`` and ``b`` at ``u`` in [0, 1] on a smooth (cosine) profile."""
    w = 0.5 - 0.5 * math.cos(math.pi * min(max(u, 0.0), 1.0))

    def mix(x: float, y: float) -> float:
        return x + (y - x) * w

    return _Pose(
        b.gesture,
        (mix(a.palm_px[0], b.palm_px[0]), mix(a.palm_px[1], b.palm_px[1])),
        mix(a.palm_size_px, b.palm_size_px),
        mix(a.roll_rad, b.roll_rad),
        mix(a.pinch, b.pinch),
    )


def fit_formation(
    shape: str, targets_m: FloatArray, max_rotation_rad: float
) -> tuple[FloatArray, float, float]:
    """Centre ``(3,)``, spacing [m] and rotation [rad] of the ``shape`` formation nearest the targets.

    What a person reads off the floor: the targets' centroid, and the rotation (within the hand's
    reach, ``max_rotation_rad``) and spacing whose slots best match the targets in some order.
    """
    from scipy.optimize import linear_sum_assignment

    center = targets_m.mean(axis=0)
    rel = targets_m[:, :2] - center[:2]
    best = (math.inf, 1.0, 0.0)
    for rotation in np.linspace(-max_rotation_rad, max_rotation_rad, 241):
        unit = formation_slots(shape, len(targets_m), np.zeros(3), 1.0, float(rotation))[:, :2]
        cost = np.linalg.norm(rel[:, None] - unit[None], axis=2)
        rows, cols = linear_sum_assignment(cost)
        u, r = unit[cols], rel[rows]
        spacing = float(np.sum(u * r) / max(np.sum(u * u), 1e-12))
        residual = float(np.sum((r - spacing * u) ** 2)) + 1e-9 * abs(rotation)
        if residual < best[0]:
            best = (residual, spacing, float(rotation))
    return center, best[1], best[2]


_TLX_BASE = {
    "hand": {
        "mental": 0.2,
        "physical": 0.5,
        "temporal": 0.15,
        "performance": 0.25,
        "effort": 0.05,
        "frustration": 0.25,
    },
    "mouse": {
        "mental": 0.1,
        "physical": 0.05,
        "temporal": 0.2,
        "performance": 0.05,
        "effort": 0.05,
        "frustration": 0.05,
    },
}
"""Mean rating of each TLX subscale as a fraction of its scale, by input: the paper's medians of
the tracing task on its 1-7 scale (Fig. 10: physical 4.0 vs 1.0, frustration and performance
2.5 vs 1.0, effort 1.0 for both, more time pressure with the mouse), (median - 1) / 6."""
_LIKERT_BASE = {"hand": 0.05, "mouse": 0.25}
"""The same for the Likert items: intuitiveness, 1 = intuitive, median 1.0 by hand, 2.5 by mouse."""


def questionnaire_answers(
    questionnaire: dict[str, Any], input_name: str | None, person: Person, rng: np.random.Generator
) -> dict[str, Any]:
    """Seeded plausible answers to a questionnaire dict (its own scales and choices)."""
    base = _TLX_BASE.get(input_name or "hand", _TLX_BASE["hand"])
    answers: dict[str, Any] = {}
    for item in questionnaire["items"]:
        if item["questionnaire"] == "tlx":
            mean = base.get(item["id"], 0.4) + person.workload
        else:
            mean = _LIKERT_BASE.get(input_name or "hand", 0.7)
        fraction = float(np.clip(mean + rng.normal(0.0, 0.12), 0.0, 1.0))
        lo, hi, step = item["min"], item["max"], item["step"]
        value = lo + round(fraction * (hi - lo) / step) * step
        answers.setdefault(item["questionnaire"], {})[item["id"]] = value
    pairs = questionnaire.get("pairs") or []
    if pairs:
        answers["tlx_pairs"] = {
            f"{a}|{b}": a
            if base.get(a, 0.4) + rng.normal(0, 0.1) >= base.get(b, 0.4) + rng.normal(0, 0.1)
            else b
            for a, b in pairs
        }
    choices = questionnaire.get("preference")
    if choices:
        scores = [(0.6 if c.startswith("hand") else 0.4) + rng.normal(0.0, 0.3) for c in choices]
        answers["preference"] = choices[int(np.argmax(scores))]
    return answers
