"""Whole study sessions: simulated participants through the real pipeline, headless, via the CLI.

A 2-participant study runs end to end (``swarmpaint study run --simulate --headless``); a run
killed with SIGINT after its first stored trial keeps it, and running the participant again
resumes with the trials left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint import config
from swarmpaint.app.backends import make_backend
from swarmpaint.app.cli import main
from swarmpaint.app.study_runs import StudyPublisher, run_participant
from swarmpaint.session import OperatorSession
from swarmpaint.study.db import StudyDB
from swarmpaint.study.report import write_report
from swarmpaint.study.scoring import pattern_polyline, tracing_score
from swarmpaint.study.studyfile import bundled_study_text, load_study, parse_study, plan
from swarmpaint.study.trials import ConditionBlock
from swarmpaint.swarm.fleet import Fleet

STUDY = """
name = "ci"
keep_best = 1
[[conditions]]
id = "hand-drawing"
input = "hand"
control_mode = "drawing"
[[conditions]]
id = "mouse-drawing"
input = "mouse"
control_mode = "drawing"
[[conditions]]
id = "hand-formation"
input = "hand"
control_mode = "formation"
[[tasks]]
kind = "tracing"
conditions = ["hand-drawing"]
items = ["triangle"]
[[tasks]]
kind = "tracing"
conditions = ["mouse-drawing"]
items = ["triangle"]
repetitions = 2
[[tasks]]
kind = "targeting"
conditions = ["hand-formation"]
items = ["line"]
"""


@pytest.mark.slow
def test_a_simulated_study_of_two_participants_runs_headless_through_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "ci.toml"
    path.write_text(STUDY, encoding="utf-8")
    for pid in ("P01", "P02"):
        argv = [
            "study",
            "run",
            "--study",
            str(path),
            "--participant",
            pid,
            "--simulate",
            "--headless",
        ]
        assert main(argv) == 0
    assert "finished: 4 trials stored this session, 0 left" in capsys.readouterr().out
    study = load_study(path)
    with StudyDB(tmp_path / "ci.sqlite") as db:
        trials = db.trials()
        assert Counter(t["participant_id"] for t in trials) == {"P01": 4, "P02": 4}
        assert all(t["completed"] == 1 for t in trials)
        for pid, index in (("P01", 0), ("P02", 1)):
            mine = [t for t in trials if t["participant_id"] == pid]
            planned = [(p.condition.id, p.item, p.repetition) for p in plan(study, index)]
            assert [(t["condition"], t["item"], t["repetition"]) for t in mine] == planned
            mouse = [t for t in mine if t["condition"] == "mouse-drawing"]
            best = min(mouse, key=lambda t: t["mean_error_m"])
            assert [t["kept"] for t in mouse] == [int(t is best) for t in mouse]
            assert db.sessions(pid)[-1][1] == "finished"
            answered = db.answered(pid)
            assert {c for c, kind in answered if kind == "tlx"} == set(study.condition_ids)
            assert ("*", "preference") in answered
        for t in trials:
            if t["task"] == "tracing":
                _check_tracing(db, t)
            else:
                _check_targeting(db, t)
    assert [t["condition"] for t in trials[:4]] != [
        t["condition"] for t in trials[4:]
    ]  # counterbalanced


ASSIST_STUDY = """
name = "assist"
[questionnaire]
preference = false
[[conditions]]
id = "mouse-suggest"
input = "mouse"
control_mode = "drawing"
shape_assist = "suggest"
[[conditions]]
id = "hand-suggest"
input = "hand"
control_mode = "drawing"
shape_assist = "suggest"
[[tasks]]
kind = "tracing"
conditions = ["mouse-suggest", "hand-suggest"]
items = ["square"]
repetitions = 1
"""


@pytest.mark.slow
def test_shape_assist_is_a_study_condition_whose_suggestions_are_taken(tmp_path: Path) -> None:
    """Under a suggesting shape assist the simulated person takes the fitted shape (Fly shape on
    the page, or the accept gesture): the trial is flown and scored, not timed out."""
    path = tmp_path / "assist.toml"
    path.write_text(ASSIST_STUDY, encoding="utf-8")
    argv = ["study", "run", "--study", str(path), "--participant", "P01", "--simulate"]
    assert main([*argv, "--headless"]) == 0
    with StudyDB(tmp_path / "assist.sqlite") as db:
        trials = db.trials()
    assert {t["condition"]: t["shape_assist"] for t in trials} == {
        "mouse-suggest": "suggest",
        "hand-suggest": "suggest",
    }
    assert all(t["completed"] == 1 for t in trials)  # flown, not timed out waiting for an answer
    mouse = next(t for t in trials if t["input"] == "mouse")
    assert mouse["mean_error_m"] < 0.04
    assert mouse["time_s"] < 30.0


def _check_tracing(db: StudyDB, t: dict[str, Any]) -> None:
    """The stored score is the flown path's, recomputed here from the stored stream."""
    flown = db.stream(int(t["id"]), "flown")
    truth = db.stream(int(t["id"]), "ground_truth")
    raw = db.stream(int(t["id"]), "raw")
    assert flown is not None
    assert truth is not None
    assert raw is not None
    np.testing.assert_allclose(truth[:, 1:], pattern_polyline("triangle"))
    again = tracing_score(flown[:, 1:], truth[:, 1:], 0.0)
    assert t["mean_error_m"] == pytest.approx(again.mean_error_m)
    assert t["max_error_m"] == pytest.approx(again.max_error_m)
    assert 0.005 < float(t["mean_error_m"]) < 0.15
    assert t["time_s"] == pytest.approx(raw[-1, 0] - raw[0, 0])
    low = 2.0 if t["input"] == "mouse" else 6.0
    assert low < float(t["time_s"]) < 30.0


def _check_targeting(db: StudyDB, t: dict[str, Any]) -> None:
    final = db.stream(int(t["id"]), "final")
    targets = db.stream(int(t["id"]), "targets")
    assert final is not None
    assert targets is not None
    errors = [
        e
        for (e,) in db.conn.execute(
            "SELECT error_m FROM trial_drone WHERE trial_id = ? ORDER BY drone", (t["id"],)
        )
    ]
    assert len(errors) == 3
    assert t["mean_error_m"] == pytest.approx(np.mean(errors))
    centroid = np.linalg.norm(final[:, 1:3].mean(axis=0) - targets[:, 1:3].mean(axis=0))
    assert t["centroid_error_m"] == pytest.approx(centroid)
    assert float(t["mean_error_m"]) < 0.3  # the hand put it there
    assert np.all(targets[:, 3] == 0.0)  # on the floor


RESUME_STUDY = """
name = "resume"
keep_best = 0
[[conditions]]
id = "mouse-drawing"
input = "mouse"
control_mode = "drawing"
[[tasks]]
kind = "tracing"
conditions = ["mouse-drawing"]
items = ["triangle"]
repetitions = 3
"""


@pytest.mark.slow
def test_a_run_stopped_by_sigint_keeps_its_trials_and_resumes(tmp_path: Path) -> None:
    path = tmp_path / "resume.toml"
    path.write_text(RESUME_STUDY, encoding="utf-8")
    argv = [sys.executable, "-m", "swarmpaint.app.cli", "-v", "study", "run", "--study", str(path),
            "--participant", "P09", "--simulate", "--headless"]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        argv, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
    )
    assert proc.stderr is not None
    for line in proc.stderr:
        if "study trial stored" in line:
            proc.send_signal(signal.SIGINT)
            break
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, out
    assert "stopped by SIGINT" in out
    with StudyDB(tmp_path / "resume.sqlite") as db:
        kept = db.trials("P09")
        assert 1 <= len(kept) < 3
        assert [s for _, s in db.sessions("P09")] == ["interrupted"]
    again = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300, check=False)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"{len(kept)} of 3 trials done, {3 - len(kept)} to run" in again.stdout
    with StudyDB(tmp_path / "resume.sqlite") as db:
        trials = db.trials("P09")
        assert [t["repetition"] for t in trials] == [1, 2, 3]
        assert trials[: len(kept)] == kept  # the first session's trials, untouched
        assert [s for _, s in db.sessions("P09")] == ["interrupted", "finished"]
        assert {c for c, kind in db.answered("P09") if kind == "tlx"} == {"mouse-drawing"}


class _Page:
    """The operator screen's side: what was published, and actions to hand over."""

    def __init__(self, actions: list[dict[str, Any]]) -> None:
        self.sent = actions
        self.published: list[dict[str, Any]] = []

    def publish(self, snapshot: dict[str, Any]) -> None:
        self.published.append(snapshot)

    def actions(self) -> list[dict[str, Any]]:
        out, self.sent = self.sent, []
        return out


def test_the_study_block_publishes_the_contract_and_takes_the_questionnaire(tmp_path: Path) -> None:
    cfg = config.Config()
    study = parse_study(bundled_study_text())
    last = plan(study, 0)[-1].condition.id
    with StudyDB(tmp_path / "s.sqlite") as db, Fleet(make_backend(cfg), cfg) as fleet:
        db.bind_study(study.name, study.text)
        db.participant("P01")
        session_id = db.start_session("P01")
        block = ConditionBlock.for_questionnaire(
            last, study=study, cfg=cfg, db=db, session_id=session_id, participant_id="P01",
            plan_size=34, is_last=True,
        )  # fmt: skip
        session = OperatorSession(cfg, fleet)
        answers = {"type": "study_answers", "condition": last, "answers": {"tlx": {"mental": 9}}}
        page = _Page([answers, {"type": "take_off"}])
        screen = StudyPublisher(block, page, None)
        block.step(0.0, session, fleet.state)
        assert screen.actions() == [{"type": "take_off"}]  # the session's actions pass through
        block.step(0.1, session, fleet.state)
        snap: dict[str, Any] = {"t_s": 0.1}
        screen.publish(snap)
        shown = page.published[-1]["study"]
        assert set(shown) == {
            "participant", "condition", "input", "task", "item", "trial", "trials", "state",
            "message", "pattern_m", "targets_m", "last_score", "questionnaire",
        }  # fmt: skip
        assert shown["state"] == "questionnaire"
        assert "mental" in shown["message"]  # the refusal of the bad answer, for the page
        q = shown["questionnaire"]
        assert q["condition"] == last
        assert q["preference"] == study.condition_ids
        tlx = {i["id"]: 4 for i in q["items"] if i["questionnaire"] == "tlx"}
        good = {
            "tlx": tlx,
            "likert": {"intuitiveness": 6},
            "preference": "hand-drawing",
            "comments": "ok",
        }
        block.handle({"type": "study_answers", "condition": last, "answers": good})
        block.step(0.2, session, fleet.state)
        assert block.finished
        rows = db.conn.execute(
            "SELECT condition, questionnaire, item FROM answer ORDER BY 2, 3"
        ).fetchall()
        assert ("*", "preference", "prefer") in rows
        assert ("*", "comments", "text") in rows
        assert sum(1 for c, k, _ in rows if c == last and k == "tlx") == 6


@pytest.mark.slow
@pytest.mark.browser
def test_the_questionnaires_are_answered_on_the_real_page_and_the_report_follows(
    tmp_path: Path, page: Any
) -> None:
    """Trials headless; then the served run asks each condition's questionnaire in Chromium."""
    path = tmp_path / "ci.toml"
    path.write_text(STUDY, encoding="utf-8")
    assert (
        main(
            [
                "study",
                "run",
                "--study",
                str(path),
                "--participant",
                "P01",
                "--simulate",
                "--headless",
            ]
        )
        == 0
    )
    db_path = tmp_path / "ci.sqlite"
    with StudyDB(db_path) as db, db.conn:
        db.conn.execute("DELETE FROM answer")  # the questionnaires are left to the page
    study = load_study(path)
    order = list(dict.fromkeys(t.condition.id for t in plan(study, 0)))
    lines: list[str] = []
    errors: list[BaseException] = []

    def serve() -> None:
        try:
            run_participant(
                study, db_path, "P01", config.Config(), simulate=True, port=0, announce=lines.append
            )
        except BaseException as exc:  # reported by the test below
            errors.append(exc)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    url = _url_from(lines, thread)
    page.goto(url)
    for k, cid in enumerate(order):
        page.wait_for_function(
            "(c) => document.querySelector('#study-condition').textContent === c"
            " && !document.querySelector('#study-q').hidden",
            arg=cid,
        )
        for item in ("mental", "physical", "temporal", "performance", "effort", "frustration"):
            page.locator(f"fieldset[name='tlx.{item}'] label:has(input[value='{k + 2}'])").click()
        page.locator("fieldset[name='likert.intuitiveness'] label:has(input[value='6'])").click()
        if cid == order[-1]:
            page.locator("label:has(input[name='preference'][value='mouse-drawing'])").click()
        page.locator("#btn-study-submit").click()
    thread.join(timeout=120)
    assert not thread.is_alive()
    assert errors == []
    with StudyDB(db_path) as db:
        rows = db.conn.execute(
            "SELECT condition, questionnaire, item, value, text FROM answer"
        ).fetchall()
        trials = [t for t in db.trials() if t["kept"] and t["task"] == "tracing"]
    for k, cid in enumerate(order):
        assert {(q, v) for c, q, _, v, _ in rows if c == cid} == {("tlx", k + 2.0), ("likert", 6.0)}
    assert ("*", "preference", "prefer", None, "mouse-drawing") in rows
    written = write_report(db_path, tmp_path / "report")
    table = (tmp_path / "report" / "table1.md").read_text(encoding="utf-8")
    assert tmp_path / "report" / "table1.md" in written
    for key, label in (("mean_error_m", "Mean error, m"), ("max_error_m", "Max error, m")):
        by_input = {
            i: np.mean([t[key] for t in trials if t["input"] == i]) for i in ("hand", "mouse")
        }
        row = next(line for line in table.splitlines() if line.startswith(f"| {label} |"))
        assert row == f"| {label} | {by_input['hand']:.2f} | {by_input['mouse']:.2f} |"


def _url_from(lines: list[str], thread: threading.Thread) -> str:
    """The operator screen's address, once the served run has printed it."""
    while thread.is_alive():
        for line in list(lines):
            if "http://" in line:
                return "http://" + line.split("http://", 1)[1].split()[0]
        thread.join(timeout=0.05)
    raise AssertionError(f"the served run ended before serving: {lines}")


def test_simulated_people_repeat_by_seed_and_differ_from_each_other() -> None:
    from swarmpaint.experiments.simulated_participants import make_person

    assert make_person(11, 3) == make_person(11, 3)
    people = [make_person(11, k) for k in range(6)]
    assert len({p.hand.drift_px for p in people}) == 6
    assert len({p.mouse.draw_time_s for p in people}) == 6
    assert all(0.5 < p.hand.draw_time_s[0] / 15.5 < 2.0 for p in people)


@pytest.mark.parametrize("shape", ["line", "triangle"])
@pytest.mark.parametrize("seed", range(5))
def test_a_simulated_person_reads_the_formation_off_its_targets(shape: str, seed: int) -> None:
    from swarmpaint.experiments.simulated_participants import fit_formation
    from swarmpaint.swarm.formations import formation_slots

    rng = np.random.default_rng(seed)
    center = np.array([*rng.uniform(-0.5, 0.5, 2), 0.0])
    spacing, rotation = float(rng.uniform(0.5, 1.0)), float(rng.uniform(-1.0, 1.0))
    targets = formation_slots(shape, 3, center, spacing, rotation)
    c, s, r = fit_formation(shape, targets, 1.2)
    np.testing.assert_allclose(c, center, atol=1e-9)
    assert s == pytest.approx(spacing, rel=1e-3)
    again = formation_slots(shape, 3, c, s, r)
    gaps = np.linalg.norm(again[:, None, :2] - targets[None, :, :2], axis=2).min(axis=1)
    assert gaps.max() < 0.01  # the same slots, in some order


CHILD = """
import os, sys
from swarmpaint.app.quiet import quiet_native_logs
from swarmpaint.app.study_runs import _participant_process
quiet_native_logs()  # descriptor 2 goes to /dev/null, as in every swarmpaint command
_participant_process([sys.executable, "-c", GRANDCHILD])
sys.stdin.readline()  # the test says when the participant is up
os._exit(0)  # dies at once, as a demo killed with SIGKILL
"""
GRANDCHILD = """
import signal, sys
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # held until sigwait: no race
print("swarmpaint study: error: the participant's own line", file=sys.stderr, flush=True)
print("up", flush=True)
if signal.sigwait({signal.SIGINT}) == signal.SIGINT:
    print("stopped by SIGINT", flush=True)
"""
"""A participant that waits for its SIGINT. ``signal.pause()`` hung for good, now and then,
when the signal came between the print and the pause."""


def test_a_demo_participant_shows_its_error_line_and_stops_when_the_demo_dies() -> None:
    """The participants' error lines went to the quieted descriptor 2, and a demo killed with
    SIGKILL left them running, to fly the same trials as the next demo."""
    script = CHILD.replace("GRANDCHILD", repr(GRANDCHILD))
    proc = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert proc.stdout is not None
    assert proc.stdin is not None
    assert proc.stdout.readline() == "up\n"
    proc.stdin.write("die\n")
    proc.stdin.flush()
    out, err = proc.communicate(timeout=120)  # both pipes close once the grandchild is gone
    assert out == "stopped by SIGINT\n"
    assert "the participant's own line" in err


def test_bad_camera_and_config_values_are_refused_before_anyone_is_registered(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``study run --camera missing.mp4`` ended in a traceback; ``study demo --config missing``
    started every participant, each to fail unseen."""
    path = tmp_path / "ci.toml"
    path.write_text(STUDY, encoding="utf-8")
    run = ["study", "run", "--study", str(path), "--participant", "P01"]
    with pytest.raises(SystemExit) as info:
        main([*run, "--camera", str(tmp_path / "missing.mp4")])
    assert info.value.code == 2
    assert "argument --camera: " in capsys.readouterr().err
    demo = ["study", "demo", "--out", str(tmp_path / "demo"), "--participants", "1"]
    assert main([*demo, "--config", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err
    assert "missing.toml does not exist" in err
    assert not (tmp_path / "demo").exists()
    assert not list(tmp_path.glob("*.sqlite"))


def test_a_run_that_cannot_start_takes_no_row_of_the_order(tmp_path: Path) -> None:
    """A run refused at its start (the port taken) kept the participant and a running session,
    so a mistyped id took a row of the Latin square for good."""
    import socket

    from swarmpaint.config import Config
    from swarmpaint.errors import SwarmPaintError
    from swarmpaint.study.db import StudyDB
    from swarmpaint.study.studyfile import parse_study

    study = parse_study(STUDY)
    db_path = tmp_path / "s.sqlite"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(SwarmPaintError, match=f"port {port} .* is already in use"):
            run_participant(study, db_path, "P2", Config(), simulate=True, port=port)
    with StudyDB(db_path) as db:
        assert not db.registered("P2")
        assert db.sessions("P2") == []
        assert not [k for k in db.meta() if k.startswith("running:")]
        assert db.participant("P02") == 0  # the next participant gets the first row
