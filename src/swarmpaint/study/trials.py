"""The trials of one condition, run over a real operator session (paper IV, issue 11).

A :class:`ConditionBlock` takes the remaining trials of one condition from a participant's plan,
and is stepped once per control tick by the run loop (``step(t_s, session, fleet_state)``) after
the session and the fleet have moved. It never commands the swarm beyond what an operator's
buttons do (take off when a trial starts with the swarm on the ground, clear the drawn path,
land after the condition's last trial); everything else is the participant's input through the
session. States (the snapshot's ``study.state``)::

    ready --study_next--> running --(path flown / thumbs up / time limit)--> (scored, stored)
      ^                                                               |
      +---------------------------- next trial ------------------------+
    last trial --> questionnaire --study_answers--> done

Tracing trial: the participant draws (hand: the drawing mode's pen; mouse: a mouse path) and
sends the path; the swarm flies it. The flown path is the fleet's centroid at every tick while
the path clock runs (not while it approaches the path's start). The trial ends when the path is
flown (completed), or when the session leaves the flight early (hand lost: completed = 0, scored
on what was flown), or when ``time_limit_s`` passes before a path is sent (completed = 0, scored
on the processed path if there is one). ``time_s`` is from the first pen-down to the last pen-up.

Targeting trial: targets (one per drone) lie on the floor; the participant chooses the formation
by gesture, places it by hand and ends with a thumbs up (the session's ``back`` from formation
mode); the drones' positions then are scored. ``time_limit_s`` ends it with completed = 0.
Targets are drawn per item and repetition from a fixed seed, so every participant gets the same.

Scores are defined in :mod:`swarmpaint.study.scoring`; each trial is stored at once
(:meth:`~swarmpaint.study.db.StudyDB.add_trial`).
"""

from __future__ import annotations

import logging
import zlib
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.session import Mode, OperatorSession
from swarmpaint.session.formation_control import FormationPose, HandFormationMapper
from swarmpaint.signals import signals_deferred
from swarmpaint.study import questionnaires as q
from swarmpaint.study.db import StudyDB, TrialRecord
from swarmpaint.study.scoring import pattern_polyline, targeting_score, tracing_score
from swarmpaint.study.studyfile import PlannedTrial, Study, ground_truth_item
from swarmpaint.swarm.formations import Shape, formation_slots
from swarmpaint.trajectory.processing import screen_to_world

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

FLIGHT_LIMIT_S = 180.0
"""Longest a sent path may take to fly before the trial is ended as incomplete [s]."""
TARGET_SPREAD_M = 0.35
"""Targets' centre lies within this of the zone's centre in x and y [m]."""


class FleetStateView(Protocol):
    """What a block reads of a fleet state (:class:`swarmpaint.swarm.fleet.FleetState`)."""

    @property
    def phase(self) -> Any: ...
    @property
    def positions_m(self) -> FloatArray: ...
    @property
    def airborne(self) -> npt.NDArray[np.bool_]: ...
    @property
    def approaching(self) -> bool: ...


def ground_truth(study: Study, trial: PlannedTrial) -> FloatArray:
    """The pattern ``(m, 3)`` [m] a tracing trial is scored against."""
    item = ground_truth_item(trial.task, trial.item)
    if item in study.path_files:
        return study.path_files[item]
    return pattern_polyline(item, trial.task.size_m)


def targets_for(trial: PlannedTrial, cfg: Config) -> FloatArray:
    """Targets ``(n, 3)`` on the floor for a targeting trial (the same for every participant)."""
    rng = np.random.default_rng(zlib.crc32(f"{trial.item}:{trial.repetition}".encode()))
    s = cfg.session
    center = np.array(
        [*rng.uniform(-TARGET_SPREAD_M, TARGET_SPREAD_M, 2), cfg.swarm.takeoff_height_m]
    )
    spacing = float(rng.uniform(s.min_spacing_m + 0.15, s.max_spacing_m - 0.15))
    rotation = float(rng.uniform(-0.5, 0.5))
    shape = Shape(trial.item)
    mapper = HandFormationMapper(cfg, trial.task.n_drones)
    pose = mapper.clamp(FormationPose(center, spacing, rotation), shape)
    slots = formation_slots(
        shape, trial.task.n_drones, pose.center_m, pose.spacing_m, pose.rotation_rad
    )
    slots[:, 2] = 0.0
    return slots


def questionnaire_settings(study: Study) -> q.QuestionnaireSettings:
    """The questionnaire settings of ``study`` in the form :mod:`.questionnaires` takes."""
    s = study.questionnaire
    items = tuple(
        q.likert_item(i.id) if i.id in q.BUILTIN_LIKERT else q.likert_item(i.id, i.text)
        for i in s.likert
    )
    return q.QuestionnaireSettings(
        s.scale, s.weighted, items, s.preference, tuple(study.condition_ids)
    )


@dataclass
class _Running:
    """What a running trial has seen so far."""

    trial: PlannedTrial
    start_s: float
    commands_before: int
    paths_before: int
    flying_since_s: float | None = None
    drawn: tuple[FloatArray, FloatArray] | None = None
    processed: FloatArray | None = None
    processed_t: FloatArray | None = None
    was_formation: bool = False
    targets: FloatArray | None = None
    flown: list[list[float]] = field(default_factory=list)
    """Rows ``t_s, x_m, y_m, z_m`` of the centroid while the path clock runs."""
    track: list[list[float]] = field(default_factory=list)
    """Rows ``t_s, x_m, y_m, z_m`` of the centroid during a targeting trial."""


class ConditionBlock:
    """The remaining trials of one condition and its questionnaire (module docstring).

    ``trials``: this condition's trials still to run, in plan order; ``plan_size`` and the
    trials' ``index`` number them for the screen. ``ask``: whether its questionnaire is still to
    be answered; ``is_last``: the participant's last condition (the preference question);
    ``pairs_done``: the weighted TLX's pairs were answered before.
    """

    def __init__(
        self,
        study: Study,
        cfg: Config,
        db: StudyDB,
        session_id: int,
        participant_id: str,
        trials: list[PlannedTrial],
        plan_size: int,
        *,
        ask: bool = True,
        is_last: bool = False,
        pairs_done: bool = False,
    ) -> None:
        if not trials and not ask:
            raise InputDataError("a condition block needs trials or a questionnaire")
        self.study, self.cfg, self.db = study, cfg, db
        self.session_id, self.participant_id = session_id, participant_id
        self.trials = list(trials)
        self.plan_size = plan_size
        self.ask, self.is_last, self.pairs_done = ask, is_last, pairs_done
        self.condition = trials[0].condition if trials else None
        self.state = "ready" if trials else "questionnaire"
        self.message = "press Start trial" if trials else "please answer the questionnaire"
        self.last_score: dict[str, float | None] | None = None
        self.stored: list[TrialRecord] = []
        self._next = 0
        self._run: _Running | None = None
        self._actions: deque[dict[str, Any]] = deque()
        self._start_asked = False
        self._questionnaire: dict[str, Any] | None = None
        self._landing = False
        self._shown_cache: dict[int, tuple[list[Any] | None, list[Any] | None]] = {}

    @classmethod
    def for_questionnaire(cls, condition_id: str, **kwargs: Any) -> ConditionBlock:
        """A block with only the questionnaire of ``condition_id`` left (a resumed run)."""
        block = cls(trials=[], **kwargs)
        block.condition = block.study.condition(condition_id)
        return block

    # -- input from the run loop -------------------------------------------------------------

    def handle(self, action: dict[str, Any]) -> None:
        """A study action from the page (or a simulated participant): taken at the next step."""
        self._actions.append(action)

    @property
    def finished(self) -> bool:
        """True once every trial is stored and the questionnaire answered."""
        return self.state == "done"

    @property
    def current(self) -> PlannedTrial | None:
        """The trial that is ready or running, or None."""
        return self.trials[self._next] if self._next < len(self.trials) else None

    def step(self, t_s: float, session: OperatorSession, state: FleetStateView) -> None:
        """One tick at loop time ``t_s``: take actions, follow the trial, store it when done."""
        self._ask_if_due(session)
        while self._actions:
            self._take(self._actions.popleft())
        if self.state == "ready" and self._start_asked:
            self._try_start(t_s, session)
        elif self.state == "running" and self._run is not None:
            if self._run.trial.task.kind == "tracing":
                self._follow_tracing(t_s, session, state)
            else:
                self._follow_targeting(t_s, session, state)
        self._ask_if_due(session)

    def _ask_if_due(self, session: OperatorSession) -> None:
        """Once the trials are done: land the swarm and put up the questionnaire."""
        if self.state == "questionnaire" and self._questionnaire is None:
            self._land(session)
            self._questionnaire = q.questionnaire_for(
                questionnaire_settings(self.study),
                self._condition_id,
                self.is_last,
                self.pairs_done,
            )

    @property
    def _condition_id(self) -> str:
        assert self.condition is not None
        return self.condition.id

    def _take(self, action: dict[str, Any]) -> None:
        kind = action.get("type")
        if kind == "study_next":
            if self.state == "ready":
                self._start_asked = True
            return
        if kind == "study_answers" and self.state == "questionnaire":
            self._answers(action)

    def _answers(self, action: dict[str, Any]) -> None:
        assert self._questionnaire is not None
        if action.get("condition") != self._condition_id:
            self.message = (
                f"answers for {action.get('condition')!r} ignored: this is {self._condition_id!r}"
            )
            return
        try:
            rows = q.validate_answers(self._questionnaire, action.get("answers"))
        except InputDataError as exc:
            self.message = str(exc)
            return
        mine = [
            r for r in rows if not (self.is_last and r.questionnaire in (q.PREFERENCE, q.COMMENTS))
        ]
        shared = [r for r in rows if r not in mine]
        self.db.add_answers(self.participant_id, self._condition_id, mine, shared)
        self.state = "done"
        self.message = "thank you: study finished" if self.is_last else "condition finished"

    # -- starting a trial --------------------------------------------------------------------

    def _try_start(self, t_s: float, session: OperatorSession) -> None:
        trial = self.current
        assert trial is not None
        if session.mode == Mode.LANDED:
            session.request("take_off")
            self.message = "taking off"
            return
        startable = {Mode.HOVER, Mode.DRAW} | (
            {Mode.FORMATION} if trial.task.kind == "targeting" else set()
        )
        if session.mode not in startable or not session.fleet.is_idle:
            self.message = f"waiting for the swarm to hover ({session.mode} mode)"
            return
        session.request("clear_path")
        self._start_asked = False
        self._run = _Running(trial, t_s, session.commands_total, session.paths_flown)
        if trial.task.kind == "targeting":
            self._run.targets = targets_for(trial, self.cfg)
        self.state = "running"
        self.message = self._instructions(trial)

    def _instructions(self, trial: PlannedTrial) -> str:
        if trial.task.kind == "targeting":
            return f"place the {trial.item} formation on the targets, then thumbs up"
        how = (
            "with your finger (one), pen up (two), fly (okay)"
            if trial.condition.input == "hand"
            else "with the mouse"
        )
        return f"trace the {trial.item} {how}"

    # -- tracing -----------------------------------------------------------------------------

    def _follow_tracing(self, t_s: float, session: OperatorSession, state: FleetStateView) -> None:
        run = self._run
        assert run is not None
        if run.flying_since_s is None:
            if session.mode == Mode.FLY_PATH and session.processed_path is not None:
                self._take_off_path(run, t_s, session)
            elif t_s - run.start_s >= run.trial.task.time_limit_s:
                self._finish_tracing(run, session, completed=False)
            return
        if str(state.phase) == "following_path" and not state.approaching:
            run.flown.append([t_s, *_centroid(state)])
        flown_done = session.paths_flown > run.paths_before
        left_early = session.mode != Mode.FLY_PATH and not flown_done
        if flown_done or left_early or t_s - run.flying_since_s > FLIGHT_LIMIT_S:
            self._finish_tracing(run, session, completed=flown_done)

    def _record(self, run: _Running, task: str, time_s: float, **scores: Any) -> TrialRecord:
        """The trial of ``run`` as stored: its condition and item, then the task's scores."""
        c = run.trial.condition
        return TrialRecord(
            self.participant_id, c.id, c.input, c.control_mode, c.shape_assist, task,
            run.trial.item, run.trial.repetition, time_s, **scores,
        )  # fmt: skip

    def _take_off_path(self, run: _Running, t_s: float, session: OperatorSession) -> None:
        t, points_px, _ = session.path.to_arrays()
        run.drawn = (t, points_px)
        assert session.processed_path is not None
        run.processed = session.processed_path.points_m
        run.processed_t = session.processed_path.t_s
        run.flying_since_s = t_s
        self.message = "the swarm flies your path"

    def _finish_tracing(self, run: _Running, session: OperatorSession, completed: bool) -> None:
        if run.drawn is None and not session.path.is_empty:
            t, points_px, _ = session.path.to_arrays()
            run.drawn = (t, points_px)
        truth = ground_truth(self.study, run.trial)
        flown = np.asarray(run.flown, dtype=np.float64).reshape(-1, 4)
        if run.flying_since_s is None:
            flown = flown[:0]
        streams: dict[str, FloatArray] = {"ground_truth": truth}
        time_s = run.trial.task.time_limit_s
        if run.drawn is not None and len(run.drawn[0]):
            t, points_px = run.drawn
            raw = screen_to_world(points_px, None, self.cfg.screen, self.cfg.zone)
            streams["raw"] = np.column_stack([t, raw])
            time_s = float(t[-1] - t[0]) if completed or run.flying_since_s is not None else time_s
        if run.processed is not None and run.processed_t is not None:
            streams["processed"] = np.column_stack([run.processed_t, run.processed])
        if len(flown):
            streams["flown"] = flown
        scored = flown[:, 1:] if len(flown) >= 2 else run.processed
        score = None if scored is None else tracing_score(scored, truth, time_s)
        record = self._record(
            run,
            "tracing",
            time_s,
            max_error_m=None if score is None else score.max_error_m,
            mean_error_m=None if score is None else score.mean_error_m,
            rmse_m=None if score is None else score.rmse_m,
            completed=completed,
            streams=streams,
        )
        self._store(record, session)

    # -- targeting ---------------------------------------------------------------------------

    def _follow_targeting(
        self, t_s: float, session: OperatorSession, state: FleetStateView
    ) -> None:
        run = self._run
        assert run is not None
        assert run.targets is not None
        new = (
            list(session.commands)[-(session.commands_total - run.commands_before) :]
            if session.commands_total > run.commands_before
            else []
        )
        run.commands_before = session.commands_total
        run.was_formation = run.was_formation or session.mode == Mode.FORMATION
        ended = any(c.name == "back" for c in new) and run.was_formation
        timed_out = t_s - run.start_s >= run.trial.task.time_limit_s
        if not (ended or timed_out):
            run.track.append([t_s, *_centroid(state)])
            return
        final = np.asarray(state.positions_m, dtype=np.float64)
        time_s = (new[-1].t_s if ended else t_s) - run.start_s
        score = targeting_score(final, run.targets, time_s)
        track = np.asarray(run.track, dtype=np.float64).reshape(-1, 4)
        record = self._record(
            run,
            "targeting",
            score.time_s,
            max_error_m=score.max_error_m,
            mean_error_m=score.mean_error_m,
            rmse_m=None,
            centroid_error_m=score.centroid_error_m,
            completed=bool(ended),
            drone_errors_m=score.drone_errors_m,
            streams={"targets": run.targets, "final": final, "centroid_track": track},
        )
        self._store(record, session)

    # -- storing -----------------------------------------------------------------------------

    def _store(self, record: TrialRecord, session: OperatorSession) -> None:
        with signals_deferred():  # a stop signal never loses the trial just finished
            self.db.add_trial(self.session_id, record, self.study.keep_best)
            self.stored.append(record)
        self.last_score = {
            "mean_error_m": record.mean_error_m,
            "max_error_m": record.max_error_m,
            "rmse_m": record.rmse_m,
            "time_s": record.time_s,
        }
        log.info(
            "study trial stored: %s %s %s #%d",
            record.condition,
            record.task,
            record.item,
            record.repetition,
        )
        self._run = None
        self._next += 1
        if self.current is not None:
            self.state, self.message = "ready", "press Start trial for the next trial"
        elif self.ask:
            self.state, self.message = (
                "questionnaire",
                "condition finished: please answer the questionnaire",
            )
        else:
            self._land(session)
            self.state, self.message = "done", "condition finished"

    def _land(self, session: OperatorSession) -> None:
        if not self._landing and session.mode != Mode.LANDED:
            session.request("land")
        self._landing = True

    # -- the screen --------------------------------------------------------------------------

    def _shown(self, trial: PlannedTrial) -> tuple[list[Any] | None, list[Any] | None]:
        """The pattern or the targets of ``trial`` for the screen (computed once a trial)."""
        if trial.index not in self._shown_cache:
            if trial.task.kind == "tracing":
                shown = (ground_truth(self.study, trial).round(4).tolist(), None)
            else:
                shown = (None, targets_for(trial, self.cfg).round(4).tolist())
            self._shown_cache = {trial.index: shown}
        return self._shown_cache[trial.index]

    def snapshot(self) -> dict[str, Any]:
        """The snapshot's ``study`` block (the study contract)."""
        trial = self.current or (self.trials[-1] if self.trials else None)
        pattern = targets = None
        if trial is not None and self.state in ("ready", "running"):
            pattern, targets = self._shown(trial)
        return {
            "participant": self.participant_id,
            "condition": None if self.condition is None else self.condition.id,
            "input": None if self.condition is None else self.condition.input,
            "task": None if trial is None else trial.task.kind,
            "item": None if trial is None else trial.item,
            "trial": None if trial is None else trial.index + 1,
            "trials": self.plan_size,
            "state": self.state,
            "message": self.message,
            "pattern_m": pattern,
            "targets_m": targets,
            "last_score": self.last_score,
            "questionnaire": self._questionnaire if self.state == "questionnaire" else None,
        }


def _centroid(state: FleetStateView) -> FloatArray:
    positions = np.asarray(state.positions_m, dtype=np.float64)
    airborne = np.asarray(state.airborne, dtype=bool)
    chosen = positions[airborne] if airborne.any() else positions
    return np.asarray(chosen.mean(axis=0), dtype=np.float64)
