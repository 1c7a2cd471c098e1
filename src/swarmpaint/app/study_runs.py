"""Running a study session: a participant's remaining trials over the real pipeline (issue 11).

:func:`run_participant` opens the study database, finds the participant's plan
(:func:`swarmpaint.study.studyfile.plan`) and what is already stored, and runs each remaining
condition as one block (:class:`~swarmpaint.study.trials.ConditionBlock`) in its own run loop
(:class:`~swarmpaint.app.runtime.Runtime`), the swarm taking off at the block's first trial and
landing after its last. The block sees the loop through two small adapters: a publisher that
puts the snapshot's ``study`` block in and takes the study actions (``study_next``,
``study_answers``) out of the operator screen's actions, and the loop's ``until`` callback that
steps the block after every tick.

- ``simulate``: a :class:`~swarmpaint.experiments.simulated_participants.SimulatedParticipant`
  gives the hand frames and the mouse paths (headless: the questionnaires too);
- ``headless``: no operator screen, the simulator's clock (as fast as the CPU allows);
  otherwise the operator screen is served at wall-clock pace, with the webcam unless simulated.

Ctrl-C, SIGTERM and SIGHUP end the loop (:func:`~swarmpaint.signals.stop_on_signals`): the
finished trials are already stored, the session is marked ``interrupted``, the fleet lands, and
running the same participant again resumes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarmpaint.app.operator_runs import camera_producer, make_fleet, preflight
from swarmpaint.app.runtime import (
    FrameDrops,
    FrameFeed,
    Publisher,
    Runtime,
    ThreadedFrames,
)
from swarmpaint.config import Config
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.experiments.simulated_participants import (
    SimulatedParticipant,
    check_simulable,
    make_person,
)
from swarmpaint.session import Mode
from swarmpaint.signals import stop_on_signals
from swarmpaint.study import questionnaires as q
from swarmpaint.study.db import StudyDB, check_participant_id
from swarmpaint.study.studyfile import PlannedTrial, Study, plan
from swarmpaint.study.trials import ConditionBlock
from swarmpaint.vehicles.clock import Clock, SimClock, WallClock

log = logging.getLogger(__name__)

STUDY_ACTIONS = frozenset({"study_next", "study_answers"})
"""Operator-screen actions that go to the study, not to the session."""
SIMULATION_SEED = 11
"""Seed of the simulated people (with each participant's order index)."""
BLOCK_LIMIT_S = 3600.0
"""Longest loop time one condition may take in a headless run [s]."""
HEADLESS_PUBLISH_HZ = 1.0
"""Snapshots a headless run builds per second (nobody looks; the participant reads the block)."""


@dataclasses.dataclass(frozen=True)
class StudyOutcome:
    """How a session ended."""

    participant_id: str
    order_index: int
    trials_stored: int
    trials_left: int
    stopped_by: str | None
    """The signal that stopped it, or None when every block finished."""


class StudyPublisher:
    """The operator screen as the run loop sees it in study mode (module docstring)."""

    def __init__(
        self,
        block: ConditionBlock,
        inner: Publisher | None,
        participant: SimulatedParticipant | None,
    ) -> None:
        self.block, self.inner, self.participant = block, inner, participant

    def publish(self, snapshot: dict[str, Any]) -> None:
        """Add the ``study`` block and pass the snapshot on."""
        snapshot["study"] = self.block.snapshot()
        if self.inner is not None:
            self.inner.publish(snapshot)

    def actions(self) -> list[dict[str, Any]]:
        """The page's and the participant's actions; the study ones go to the block."""
        actions = [] if self.inner is None else list(self.inner.actions())
        if self.participant is not None:
            actions += self.participant.actions()
        for action in actions:
            if action.get("type") in STUDY_ACTIONS:
                self.block.handle(action)
        return [a for a in actions if a.get("type") not in STUDY_ACTIONS]


def study_config(cfg: Config, study: Study, shape_assist: str) -> Config:
    """``cfg`` for one condition: its shape assist, the study's swarm size."""
    drones = {t.n_drones for t in study.tasks if t.kind == "targeting"}
    cfg = cfg.replace("trajectory", shape_assist=shape_assist)
    return cfg.replace("swarm", n_drones=drones.pop()) if drones else cfg


def _blocks(
    study: Study, db: StudyDB, pid: str, order_index: int
) -> list[tuple[str, list[PlannedTrial], bool]]:
    """``(condition id, trials left, questionnaire to ask)`` of each condition not finished."""
    trials = plan(study, order_index)
    done = db.done_trials(pid)
    answered = {c for c, kind in db.answered(pid) if kind == q.TLX}
    out: list[tuple[str, list[PlannedTrial], bool]] = []
    for cid in dict.fromkeys(t.condition.id for t in trials):
        left = [
            t
            for t in trials
            if t.condition.id == cid and (cid, t.task.kind, t.item, t.repetition) not in done
        ]
        ask = cid not in answered
        if left or ask:
            out.append((cid, left, ask))
    return out


def run_participant(
    study: Study,
    db_path: str | Path,
    participant_id: str,
    cfg: Config,
    *,
    simulate: bool = False,
    headless: bool = False,
    port: int | None = None,
    camera: int | str = 0,
    announce: Callable[[str], None] = log.info,
) -> StudyOutcome:
    """Run (or resume) one participant's session of ``study`` (module docstring)."""
    check_participant_id(participant_id)
    if simulate:
        check_simulable(study)
    if headless and not simulate:
        raise ConfigError(
            "--headless needs --simulate: a real participant needs the operator screen"
        )
    with StudyDB(db_path) as db:
        db.bind_study(study.name, study.text)
        db.claim(participant_id)
        known = db.registered(participant_id)
        try:
            order_index = db.participant(participant_id, simulated=simulate)
            blocks = _blocks(study, db, participant_id, order_index)
            total = len(plan(study, order_index))
            left = sum(len(b[1]) for b in blocks)
            announce(
                f"participant {participant_id} (order {order_index}): {total - left} of {total} trials done, {left} to run"
            )
            if not blocks:
                return StudyOutcome(participant_id, order_index, 0, 0, None)
            session_id = db.start_session(participant_id)
            person = make_person(SIMULATION_SEED, order_index) if simulate else None
            runner = _Runner(study, cfg, db, session_id, participant_id, total, person, headless)
            stopped = runner.run(blocks, port, camera, announce)
            db.end_session(session_id, "interrupted" if stopped else "finished")
        except BaseException:
            if not known:  # failed before anything was stored: no row of the order is taken
                with contextlib.suppress(InputDataError):
                    db.forget_unstarted(participant_id)
            raise
        finally:
            db.release(participant_id)
        stored = runner.stored
    return StudyOutcome(participant_id, order_index, stored, left - stored, stopped)


class _Runner:
    """The blocks of one session, one run loop each, under one clock and one screen."""

    def __init__(
        self, study: Study, cfg: Config, db: StudyDB, session_id: int, pid: str, total: int,
        person: Any, headless: bool,
    ) -> None:  # fmt: skip
        self.study, self.cfg, self.db = study, cfg, db
        self.session_id, self.pid, self.total = session_id, pid, total
        self.person, self.headless = person, headless
        self.stored = 0

    def run(
        self, blocks: list[tuple[str, list[PlannedTrial], bool]], port: int | None,
        camera: int | str, announce: Callable[[str], None],
    ) -> str | None:  # fmt: skip
        """Every block in order; the signal that stopped them, or None."""
        with stop_on_signals():
            if self.headless:
                return self._blocks(blocks, SimClock(), None, None)
            from swarmpaint.ui.server import OperatorServer

            preflight(study_config(self.cfg, self.study, "off"))
            with OperatorServer(
                self.cfg.ui.host, self.cfg.ui.port if port is None else port, self.cfg.ui.token
            ) as server:
                for line in server.announcement():
                    announce(line)
                clock = WallClock()
                if self.person is not None:
                    return self._blocks(blocks, clock, server, None)
                feed = ThreadedFrames(camera_producer(self.cfg, camera, clock, drops=FrameDrops()))
                feed.open()
                try:
                    return self._blocks(blocks, clock, server, feed)
                finally:
                    feed.close()

    def _blocks(
        self, blocks: list[tuple[str, list[PlannedTrial], bool]], clock: Clock,
        server: Publisher | None, camera: FrameFeed | None,
    ) -> str | None:  # fmt: skip
        pairs_done = any(kind == q.TLX_PAIRS for _, kind in self.db.answered(self.pid))
        for i, (cid, trials, ask) in enumerate(blocks):
            condition = self.study.condition(cid)
            cfg = study_config(self.cfg, self.study, condition.shape_assist)
            block = ConditionBlock(
                self.study, cfg, self.db, self.session_id, self.pid, trials, self.total,
                ask=ask, is_last=i == len(blocks) - 1 and cid == _last_condition(self.study, self.db, self.pid),
                pairs_done=pairs_done,
            ) if trials else ConditionBlock.for_questionnaire(
                cid, study=self.study, cfg=cfg, db=self.db, session_id=self.session_id,
                participant_id=self.pid, plan_size=self.total,
                is_last=cid == _last_condition(self.study, self.db, self.pid), pairs_done=pairs_done,
            )  # fmt: skip
            stopped = self._block(block, cfg, clock, server, camera)
            self.stored += len(block.stored)
            if stopped:
                return stopped
            pairs_done = pairs_done or self.study.questionnaire.weighted
        return None

    def _block(
        self, block: ConditionBlock, cfg: Config, clock: Clock, server: Publisher | None,
        camera: FrameFeed | None,
    ) -> str | None:  # fmt: skip
        participant = None
        if self.person is not None:
            participant = SimulatedParticipant(self.person, cfg, answer=server is None)
        feed: FrameFeed | None = participant if participant is not None else camera
        assert feed is not None  # a served run without a simulated participant has the camera
        publisher = StudyPublisher(block, server, participant)

        def until(rt: Runtime) -> bool:
            assert rt.session is not None
            block.step(rt.t_s, rt.session, rt.fleet.state)
            if participant is not None:
                participant.observe(rt.t_s, block.snapshot())
            return block.finished and rt.session.mode == Mode.LANDED

        with make_fleet(cfg) as fleet:
            hz = HEADLESS_PUBLISH_HZ if server is None else 20.0
            runtime = Runtime(cfg, fleet, feed, clock, publisher=publisher, publish_hz=hz)
            limit = BLOCK_LIMIT_S if self.headless else None
            result = runtime.run(until=until, max_duration_s=limit)
        if result.stopped_by is None and not block.finished:
            log.warning("condition %s did not finish within %.0f s", block.condition, BLOCK_LIMIT_S)
            return "time limit"
        return result.stopped_by


def _last_condition(study: Study, db: StudyDB, pid: str) -> str:
    """The participant's last condition in plan order."""
    order_index = db.participant(pid)
    return plan(study, order_index)[-1].condition.id


def run_simulated_study(
    study_path: Path,
    db_path: Path,
    participant_ids: list[str],
    *,
    jobs: int = 1,
    config_path: str | None = None,
    announce: Callable[[str], None] = log.info,
) -> int:
    """Simulated participants of the study file at ``study_path``, ``jobs`` at a time, headless.

    Each participant is one ``swarmpaint study run --simulate --headless`` process (so a
    stopped demo resumes like any session); they are registered here first, in order, so their
    order indices (and Latin-square rows) do not depend on which process starts first. Returns
    0, or 130 when a signal stopped it (the running participants are stopped with SIGINT and
    keep their finished trials).
    """
    from swarmpaint.study.studyfile import load_study

    study = load_study(study_path)
    with StudyDB(db_path) as db:
        db.bind_study(study.name, study.text)
        for pid in participant_ids:
            db.participant(pid, simulated=True)
    command = [sys.executable, "-m", "swarmpaint.app.cli", "study", "run", "--study", str(study_path),
               "--db", str(db_path), "--simulate", "--headless"]  # fmt: skip
    if config_path is not None:
        command += ["--config", config_path]
    waiting, running = list(participant_ids), list[subprocess.Popen[bytes]]()
    status = 0
    try:
        with stop_on_signals():
            while running or (waiting and status == 0):
                while waiting and status == 0 and len(running) < max(jobs, 1):
                    pid = waiting.pop(0)
                    announce(f"participant {pid}: started")
                    running.append(_participant_process([*command, "--participant", pid]))
                done = _wait_any(running)
                running.remove(done)
                status = status or done.returncode
    except KeyboardInterrupt:
        _stop(running)
        return 130
    return status


def _participant_process(argv: list[str]) -> subprocess.Popen[bytes]:
    """One participant's ``study run``, writing its error lines where this process writes its own
    (descriptor 2 itself is quieted for the native libraries), and stopped with SIGINT when this
    process dies, so that a killed demo leaves no participant running on behind it."""
    try:
        stderr: int | None = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        stderr = None  # a captured stream: the child inherits descriptor 2
    return subprocess.Popen(argv, stderr=stderr, preexec_fn=_stop_with_parent)


def _stop_with_parent() -> None:
    """In the child: SIGINT when the parent dies (Linux ``PR_SET_PDEATHSIG``; elsewhere nothing)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGINT)  # 1 = PR_SET_PDEATHSIG


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    """SIGINT to each process (it stores what it finished and marks its session), then wait."""
    for proc in procs:
        proc.send_signal(signal.SIGINT)
    for proc in procs:
        proc.wait()


def _wait_any(procs: list[subprocess.Popen[bytes]]) -> subprocess.Popen[bytes]:
    """The first of ``procs`` to end (each is polled in turn, a second at most)."""
    while True:
        for proc in procs:
            try:
                proc.wait(timeout=1.0 / len(procs))
            except subprocess.TimeoutExpired:
                continue
            return proc
