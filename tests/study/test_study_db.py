"""The study database (study.db): schema version, one transaction per trial, kept flags, resume, CSV."""

from __future__ import annotations

import csv
import resource
import signal
import socket
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.signals import Interrupted, stop_on_signals
from swarmpaint.study.db import (
    SCHEMA_VERSION,
    StudyDB,
    TrialRecord,
    check_participant_id,
    decode_points,
    encode_points,
    export_csv,
)


def _trial(
    rep: int, mean: float | None, completed: bool = True, item: str = "square"
) -> TrialRecord:
    return TrialRecord(
        "P01", "hand-drawing", "hand", "drawing", "off", "tracing", item, rep, 10.0 + rep,
        None if mean is None else 2 * mean, mean, None if mean is None else 1.1 * mean,
        completed=completed,
        streams={"ground_truth": np.zeros((3, 3)), "flown": np.arange(8.0).reshape(2, 4)},
    )  # fmt: skip


@pytest.fixture
def db(tmp_path: Path) -> StudyDB:
    opened = StudyDB(tmp_path / "s.sqlite").open()
    opened.bind_study("mini", "name = 'mini'\n")
    opened.participant("P01")
    return opened


def test_a_new_database_has_the_contract_schema(db: StudyDB) -> None:
    assert db.conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 1
    tables = {r[0] for r in db.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert tables == {
        "meta",
        "participant",
        "session",
        "trial",
        "trial_drone",
        "trial_stream",
        "answer",
    }
    meta = db.meta()
    assert meta["name"] == "mini"
    assert meta["study_toml"] == "name = 'mini'\n"
    assert meta["schema"] == "1"
    assert set(meta) == {"name", "study_toml", "swarmpaint_version", "created_utc", "schema"}


def test_another_schema_version_or_file_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "v2.sqlite"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE x (a)")
    conn.execute("PRAGMA user_version = 2")
    conn.commit()
    conn.close()
    with pytest.raises(
        InputDataError, match="has study schema version 2; this SwarmPaint reads version 1"
    ) as info:
        StudyDB(path).open()
    assert "\n" not in str(info.value)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all, just text" * 10)
    with pytest.raises(InputDataError, match="is not a SQLite study database"):
        StudyDB(junk).open()


def test_a_database_of_another_study_file_is_refused(db: StudyDB) -> None:
    db.bind_study("mini", "name = 'mini'\n")  # the same file: fine
    with pytest.raises(ConfigError, match="made from another version of the study file"):
        db.bind_study("mini", "name = 'mini'\nkeep_best = 1\n")


@pytest.mark.parametrize("bad", ["", "Anna Smith", "P/07", "x" * 33, "P07;drop"])
def test_participant_ids_are_codes(bad: str) -> None:
    with pytest.raises(InputDataError, match="use a code of 1-32 letters"):
        check_participant_id(bad)
    assert check_participant_id("P07_b-2") == "P07_b-2"


def test_participants_get_order_indices_in_arrival_order(db: StudyDB) -> None:
    assert db.participant("P01") == 0
    assert db.participant("P02", simulated=True) == 1
    assert db.participant("P02") == 1
    assert db.conn.execute("SELECT simulated FROM participant WHERE id = 'P02'").fetchone() == (1,)


def test_keep_best_keeps_the_lowest_mean_errors_complete_first(db: StudyDB) -> None:
    session = db.start_session("P01")
    errors = [0.05, 0.02, 0.09, 0.01, 0.04]
    for rep, e in enumerate(errors, start=1):
        db.add_trial(session, _trial(rep, e), keep_best=3)
    kept = {r["repetition"]: r["kept"] for r in db.trials()}
    assert kept == {1: 0, 2: 1, 3: 0, 4: 1, 5: 1}
    db.add_trial(session, _trial(6, 0.001, completed=False), keep_best=3)
    db.add_trial(session, _trial(1, 0.5, item="circle"), keep_best=3)
    kept = {(r["item"], r["repetition"]): r["kept"] for r in db.trials()}
    assert kept[("square", 6)] == 0  # incomplete trials come after every complete one
    assert kept[("circle", 1)] == 1  # groups are apart
    assert sum(kept.values()) == 4
    db.add_trial(session, _trial(7, 0.3), keep_best=0)
    assert all(r["kept"] == 1 for r in db.trials() if r["item"] == "square")


def test_a_trial_that_fails_while_stored_leaves_nothing_and_keeps_the_others(db: StudyDB) -> None:
    session = db.start_session("P01")
    db.add_trial(session, _trial(1, 0.03), keep_best=3)
    broken = TrialRecord(**{**_trial(2, 0.02).__dict__, "streams": {"flown": np.zeros((2, 5))}})
    with pytest.raises(InputDataError, match=r"a stream needs \(n, 3\) or \(n, 4\) rows"):
        db.add_trial(session, broken, keep_best=3)
    assert [r["repetition"] for r in db.trials()] == [1]
    assert db.conn.execute("SELECT count(*) FROM trial_stream").fetchone() == (2,)
    assert db.done_trials("P01") == {("hand-drawing", "tracing", "square", 1)}


def test_a_session_left_running_becomes_interrupted(db: StudyDB) -> None:
    first = db.start_session("P01")
    second = db.start_session("P01")
    db.end_session(second, "finished")
    assert db.sessions("P01") == [(first, "interrupted"), (second, "finished")]


def test_streams_round_trip_as_little_endian_float64(db: StudyDB) -> None:
    xyz = np.random.default_rng(1).normal(size=(5, 3))
    rows = decode_points(encode_points(xyz))
    assert np.isnan(rows[:, 0]).all()
    np.testing.assert_array_equal(rows[:, 1:], xyz)
    assert encode_points(np.ones((1, 4))) == np.ones(4, dtype="<f8").tobytes()
    trial_id = db.add_trial(db.start_session("P01"), _trial(1, 0.02), keep_best=3)
    flown = db.stream(trial_id, "flown")
    assert flown is not None
    np.testing.assert_array_equal(flown, np.arange(8.0).reshape(2, 4))
    assert db.stream(trial_id, "targets") is None


def test_answers_replace_and_export_writes_three_csv_files(db: StudyDB, tmp_path: Path) -> None:
    session = db.start_session("P01")
    trial = TrialRecord(
        "P01", "hand-formation", "hand", "formation", "off", "targeting", "line", 1, 7.5,
        0.2, 0.1, None, 0.05, drone_errors_m=(0.1, 0.2, 0.0),
    )  # fmt: skip
    db.add_trial(session, trial, keep_best=3)
    db.add_answers(
        "P01", "hand-formation", [("tlx", "mental", 3.0, None), ("tlx", "physical", 5.0, None)]
    )
    db.add_answers("P01", "hand-formation", [("tlx", "mental", 4.0, None)])
    db.add_answers("P01", "*", [("preference", "prefer", None, "hand-formation")])
    db.close()
    paths = export_csv(tmp_path / "s.sqlite", tmp_path / "csv")
    assert [p.name for p in paths] == ["trials.csv", "drones.csv", "answers.csv"]
    trials = list(csv.DictReader((tmp_path / "csv" / "trials.csv").open(encoding="utf-8")))
    assert len(trials) == 1
    assert trials[0]["item"] == "line"
    assert float(trials[0]["centroid_error_m"]) == 0.05
    assert trials[0]["rmse_m"] == ""
    drones = list(csv.DictReader((tmp_path / "csv" / "drones.csv").open(encoding="utf-8")))
    assert [float(d["error_m"]) for d in drones] == [0.1, 0.2, 0.0]
    answers = list(csv.DictReader((tmp_path / "csv" / "answers.csv").open(encoding="utf-8")))
    by_item = {(a["condition"], a["item"]): a for a in answers}
    assert float(by_item[("hand-formation", "mental")]["value"]) == 4.0
    assert by_item[("*", "prefer")]["text"] == "hand-formation"
    assert len(answers) == 3


def _signal_during_the_next_statement(db: StudyDB) -> None:
    """SIGTERM to this process from inside SQLite, while it runs the next statement."""
    sent: list[int] = []

    def progress() -> int:
        if not sent:
            sent.append(signal.SIGTERM)
            signal.raise_signal(signal.SIGTERM)
        return 0

    db.conn.set_progress_handler(progress, 1)


def test_a_stop_signal_while_a_trial_and_answers_are_stored_waits_for_their_commit(
    db: StudyDB,
) -> None:
    """Ctrl-C or SIGTERM in the middle of a store used to roll back the trial the participant had
    just finished; now the store commits and the signal stops the run after it."""
    session = db.start_session("P01")
    _signal_during_the_next_statement(db)
    with stop_on_signals(), pytest.raises(Interrupted, match="SIGTERM"):
        db.add_trial(session, _trial(1, 0.02), keep_best=3)
    _signal_during_the_next_statement(db)
    mine, shared = [("tlx", "mental", 4.0, None)], [("comments", "text", None, "fine")]
    with stop_on_signals(), pytest.raises(Interrupted, match="SIGTERM"):
        db.add_answers("P01", "hand-drawing", mine, shared)
    db.conn.set_progress_handler(None, 1)
    assert [t["repetition"] for t in db.trials("P01")] == [1]
    assert db.answered("P01") == {("hand-drawing", "tlx"), ("*", "comments")}


def test_a_locked_database_is_one_line_and_the_trial_is_stored_once_the_lock_is_gone(
    tmp_path: Path,
) -> None:
    with StudyDB(tmp_path / "s.sqlite", lock_wait_s=0.0) as db:
        db.bind_study("mini", "name = 'mini'\n")
        db.participant("P01")
        session = db.start_session("P01")
        other = sqlite3.connect(tmp_path / "s.sqlite", isolation_level=None)
        other.execute("BEGIN EXCLUSIVE")
        with pytest.raises(InputDataError, match="stayed locked by another program for 0 s"):
            db.add_trial(session, _trial(1, 0.03), keep_best=3)
        other.execute("ROLLBACK")
        other.close()
        assert db.trials() == []
        db.add_trial(session, _trial(1, 0.03), keep_best=3)
        assert [r["repetition"] for r in db.trials()] == [1]


def test_a_read_only_database_is_one_line_naming_the_file(db: StudyDB) -> None:
    db.conn.execute("PRAGMA query_only = ON")
    with pytest.raises(InputDataError, match=r"s\.sqlite is read-only .*give a copy as --db"):
        db.participant("P02")
    with pytest.raises(InputDataError, match="is read-only"):
        db.add_answers("P01", "hand-drawing", [("tlx", "mental", 3.0, None)])


def test_another_programs_sqlite_file_is_named_as_such_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "other.sqlite"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE x (a)")
    conn.commit()
    conn.close()
    before = path.read_bytes()
    with pytest.raises(InputDataError, match="is a SQLite file of another program, not a"):
        StudyDB(path).open()
    assert path.read_bytes() == before


def test_a_damaged_database_is_refused_before_anything_is_flown_or_written(
    db: StudyDB, tmp_path: Path
) -> None:
    """A flipped page passed the opening and failed in the middle of a session, or in an export
    that had written one of its three files."""
    session = db.start_session("P01")
    for rep in range(1, 40):
        db.add_trial(session, _trial(rep, 0.01 * rep), keep_best=0)
    db.close()
    data = bytearray(db.path.read_bytes())
    assert len(data) > 8 * 4096
    data[7 * 4096 : 7 * 4096 + 64] = bytes(b ^ 0xFF for b in data[7 * 4096 : 7 * 4096 + 64])
    damaged = tmp_path / "damaged.sqlite"
    damaged.write_bytes(bytes(data))
    with pytest.raises(InputDataError, match=r"damaged.sqlite is damaged .*: restore it") as info:
        StudyDB(damaged).open()
    assert "\n" not in str(info.value)
    with pytest.raises(InputDataError, match="is damaged"):
        export_csv(damaged, tmp_path / "out")
    assert not list((tmp_path / "out").glob("*.csv"))
    assert damaged.read_bytes() == bytes(data)


def test_an_empty_file_is_not_exported_nor_turned_into_a_database(tmp_path: Path) -> None:
    empty = tmp_path / "empty.sqlite"
    empty.touch()
    with pytest.raises(InputDataError, match="is empty, not a study database"):
        export_csv(empty, tmp_path / "out")
    assert empty.stat().st_size == 0


def test_a_new_database_that_cannot_be_made_leaves_no_empty_file(tmp_path: Path) -> None:
    """A full disk refused the schema with a traceback and left a 0-byte file behind. The disk
    is made full for real: the process may write no file past 10 000 bytes."""
    path = tmp_path / "new.sqlite"
    opening = (
        "import sys\n"
        "from swarmpaint.errors import InputDataError\n"
        "from swarmpaint.study.db import StudyDB\n"
        "try:\n"
        "    StudyDB(sys.argv[1]).open()\n"
        "except InputDataError as error:\n"
        "    sys.exit(str(error))\n"
    )
    done = subprocess.run([sys.executable, "-c", opening, str(path)], capture_output=True,
                          text=True, timeout=120, preexec_fn=_limit_file_size,
                          check=False)  # fmt: skip
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip() == (
        f"cannot write to study database {path} (disk I/O error): free the disk or fix the file,"
        " then run the same participant again: the study resumes where it stopped"
    )
    assert not list(tmp_path.iterdir())


def _limit_file_size() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (10_000, 10_000))


def test_one_participant_is_run_by_one_live_process_at_a_time(db: StudyDB) -> None:
    """Two runs of one participant at once flew the same trials, and one died on the second
    copy of a trial. A mark whose process has gone (SIGKILL) is taken over."""
    other = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"],
                             stdin=subprocess.PIPE)  # fmt: skip
    try:
        with db.conn:
            db.conn.execute(
                "INSERT INTO meta (key, value) VALUES (?, ?)",
                ("running:P01", f"{socket.gethostname()} {other.pid}"),
            )
        with pytest.raises(InputDataError, match=f"P01 is being run by process {other.pid}"):
            db.claim("P01")
        db.claim("P02")  # another participant of the same study is free
    finally:
        assert other.stdin is not None
        other.stdin.close()
        other.wait()
    db.claim("P01")
    db.claim("P01")  # again by the same process
    db.release("P01")
    assert "running:P01" not in db.meta()
    assert "running:P02" in db.meta()
