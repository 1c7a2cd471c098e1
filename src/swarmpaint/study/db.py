"""The study database: one SQLite file per study (participants, sessions, trials, answers).

The schema (``PRAGMA user_version = 1``) is :data:`SCHEMA`; docs/user-study.md describes each
table. Every finished trial is written in its own transaction, so a crash or Ctrl-C keeps every
trial finished before it; :meth:`StudyDB.done_trials` tells a resumed run which trials of the plan
to skip, and :meth:`StudyDB.start_session` marks a session left ``running`` as ``interrupted``.
After each trial the ``kept`` flags of its group (participant, condition, task, item) are
recomputed: the ``keep_best`` trials with the lowest mean error are kept (0 keeps all); an
incomplete trial is kept only when fewer than ``keep_best`` trials are complete. Participant
ids are codes (:data:`PARTICIPANT_ID`), never names. :func:`export_csv` writes the trials, the
per-drone errors and the answers as CSV files.

Streams (``trial_stream.points``) are little-endian float64 arrays of shape ``(n, 4)``: columns
``t_s, x_m, y_m, z_m`` (``t_s`` NaN where a stream has no time).
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import re
import socket
import sqlite3
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint import __version__
from swarmpaint.errors import ConfigError, InputDataError
from swarmpaint.files import check_input_file, check_output_dir, write_text
from swarmpaint.signals import signals_deferred

FloatArray = npt.NDArray[np.float64]

SCHEMA_VERSION = 1
PARTICIPANT_ID = re.compile(r"[A-Za-z0-9_-]{1,32}")
"""A participant code such as ``P07``: letters, digits, ``-`` and ``_``, at most 32."""
STREAM_KINDS = ("ground_truth", "raw", "processed", "flown", "targets", "final", "centroid_track")

SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE participant (id TEXT PRIMARY KEY, order_index INTEGER NOT NULL,
  simulated INTEGER NOT NULL DEFAULT 0, created_utc TEXT NOT NULL);
CREATE TABLE session (id INTEGER PRIMARY KEY, participant_id TEXT NOT NULL REFERENCES participant(id),
  started_utc TEXT NOT NULL, ended_utc TEXT,
  status TEXT NOT NULL CHECK (status IN ('running','finished','interrupted')), recording TEXT);
CREATE TABLE trial (id INTEGER PRIMARY KEY, session_id INTEGER NOT NULL REFERENCES session(id),
  participant_id TEXT NOT NULL REFERENCES participant(id), condition TEXT NOT NULL,
  input TEXT NOT NULL CHECK (input IN ('hand','mouse')),
  control_mode TEXT NOT NULL CHECK (control_mode IN ('drawing','formation')),
  shape_assist TEXT NOT NULL DEFAULT 'off',
  task TEXT NOT NULL CHECK (task IN ('tracing','targeting')), item TEXT NOT NULL, repetition INTEGER NOT NULL,
  time_s REAL NOT NULL, max_error_m REAL, mean_error_m REAL, rmse_m REAL, centroid_error_m REAL,
  completed INTEGER NOT NULL DEFAULT 1, kept INTEGER NOT NULL DEFAULT 1, finished_utc TEXT NOT NULL,
  UNIQUE (participant_id, condition, task, item, repetition));
CREATE TABLE trial_drone (trial_id INTEGER NOT NULL REFERENCES trial(id), drone INTEGER NOT NULL,
  error_m REAL NOT NULL, PRIMARY KEY (trial_id, drone));
CREATE TABLE trial_stream (trial_id INTEGER NOT NULL REFERENCES trial(id), kind TEXT NOT NULL
  CHECK (kind IN ('ground_truth','raw','processed','flown','targets','final','centroid_track')),
  points BLOB NOT NULL, PRIMARY KEY (trial_id, kind));
CREATE TABLE answer (participant_id TEXT NOT NULL REFERENCES participant(id), condition TEXT NOT NULL,
  questionnaire TEXT NOT NULL, item TEXT NOT NULL, value REAL, text TEXT, answered_utc TEXT NOT NULL,
  PRIMARY KEY (participant_id, condition, questionnaire, item));
"""

TRIAL_COLUMNS = (
    "id", "session_id", "participant_id", "condition", "input", "control_mode", "shape_assist",
    "task", "item", "repetition", "time_s", "max_error_m", "mean_error_m", "rmse_m",
    "centroid_error_m", "completed", "kept", "finished_utc",
)  # fmt: skip


@dataclass(frozen=True)
class TrialRecord:
    """A finished trial as stored (definitions: :mod:`swarmpaint.study.scoring`)."""

    participant_id: str
    condition: str
    input: str
    control_mode: str
    shape_assist: str
    task: str
    item: str
    repetition: int
    time_s: float
    max_error_m: float | None
    mean_error_m: float | None
    rmse_m: float | None
    centroid_error_m: float | None = None
    completed: bool = True
    drone_errors_m: tuple[float, ...] = ()
    streams: dict[str, FloatArray] = field(default_factory=dict)
    """By kind (:data:`STREAM_KINDS`): ``(n, 4)`` rows ``t_s, x_m, y_m, z_m``, or ``(n, 3)``
    rows ``x_m, y_m, z_m`` (stored with ``t_s`` NaN)."""


def now_utc() -> str:
    """The time now, ISO 8601 in UTC to the second."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def check_participant_id(text: str) -> str:
    """``text`` when it is a valid participant code; else InputDataError saying what is allowed."""
    if not PARTICIPANT_ID.fullmatch(text):
        raise InputDataError(
            f"participant id {text[:40]!r} is not allowed: use a code of 1-32 letters, digits, "
            "'-' or '_' such as P07 (never a name)"
        )
    return text


def encode_points(points: npt.ArrayLike) -> bytes:
    """``(n, 4)`` rows (or ``(n, 3)`` positions, stored with NaN time) as a stream blob."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (3, 4):
        raise InputDataError(f"a stream needs (n, 3) or (n, 4) rows, got shape {p.shape}")
    if p.shape[1] == 3:
        p = np.column_stack([np.full(len(p), np.nan), p])
    return p.astype("<f8").tobytes()


def decode_points(blob: bytes) -> FloatArray:
    """A stream blob back as ``(n, 4)`` rows ``t_s, x_m, y_m, z_m``."""
    return np.frombuffer(blob, dtype="<f8").astype(np.float64).reshape(-1, 4)


class StudyDB:
    """An open study database (``with StudyDB(path) as db``; the file is made when missing)."""

    def __init__(
        self, path: str | Path, lock_wait_s: float = 30.0, read_only: bool = False
    ) -> None:
        self.path = Path(path)
        self.lock_wait_s = lock_wait_s
        """How long a write waits for another program's lock on the file before it gives up."""
        self.read_only = read_only
        """Open an existing database for reading alone (an export); nothing is made or changed."""
        self._conn: sqlite3.Connection | None = None

    def __enter__(self) -> StudyDB:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> StudyDB:
        """Open (or create) the file and check that it is a whole study database of our schema."""
        new = not self.read_only and not self.path.exists()
        if not new:
            check_input_file(self.path, "study database")
        try:
            if self.read_only:
                target = f"{self.path.resolve().as_uri()}?mode=ro"
                conn = sqlite3.connect(target, uri=True, timeout=self.lock_wait_s)
            else:
                conn = sqlite3.connect(self.path, timeout=self.lock_wait_s)
        except sqlite3.Error as exc:
            raise InputDataError(f"cannot open study database {self.path}: {exc}") from None
        try:
            self._conn = conn
            self._check_or_create(new)
        except BaseException:
            self.close()
            if new and self.path.exists() and self.path.stat().st_size == 0:
                self.path.unlink()  # the empty file this call made, not a study database
            raise
        return self

    def _check_or_create(self, new: bool) -> None:
        conn = self.conn
        try:
            conn.execute("PRAGMA foreign_keys = ON")
            version = int(conn.execute("PRAGMA user_version").fetchone()[0])
            tables = conn.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
        except sqlite3.DatabaseError as exc:
            raise InputDataError(f"{self.path} is not a SQLite study database: {exc}") from None
        try:
            damage = [] if new else [r[0] for r in conn.execute("PRAGMA quick_check(3)")]
        except sqlite3.DatabaseError as exc:
            damage = [str(exc)]
        if damage and damage != ["ok"]:
            first = " ".join(damage[0].replace("*** in database main ***", "").split())
            raise InputDataError(
                f"{self.path} is damaged ({first}): restore it from a backup or give a new "
                "--db; nothing was written to it"
            )
        if version == 0 and tables == 0:
            if self.read_only:
                raise InputDataError(
                    f"{self.path} is empty, not a study database: give the file written by "
                    "swarmpaint study run"
                )
            with self._transaction() as c:
                c.executescript(f"BEGIN; {SCHEMA} PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;")
        elif version == 0:
            raise InputDataError(
                f"{self.path} is a SQLite file of another program, not a SwarmPaint study "
                "database: give the file written by swarmpaint study run, or a new --db"
            )
        elif version != SCHEMA_VERSION:
            raise InputDataError(
                f"{self.path} has study schema version {version}; this SwarmPaint reads version "
                f"{SCHEMA_VERSION}: use the SwarmPaint version that made it"
            )

    def close(self) -> None:
        """Close the connection (every transaction is already committed)."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    @property
    def conn(self) -> sqlite3.Connection:
        """The open connection."""
        if self._conn is None:
            raise InputDataError(f"study database {self.path} is not open")
        return self._conn

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One transaction, committed on leaving; a stop signal waits for the commit instead of
        rolling back a trial or questionnaire the participant has just finished. A write SQLite
        refuses (a read-only or locked file, a full disk) is rolled back and raised as one line."""
        try:
            with signals_deferred(), self.conn as conn:
                yield conn
        except sqlite3.DatabaseError as exc:
            raise InputDataError(self._refused(exc)) from None

    def _query(self, sql: str, args: Sequence[Any] = ()) -> list[Any]:
        """The rows of one read; a file SQLite cannot read is one line, as a refused write is."""
        try:
            return self.conn.execute(sql, args).fetchall()
        except sqlite3.DatabaseError as exc:
            raise InputDataError(self._refused(exc)) from None

    def table(self, sql: str) -> tuple[list[str], list[Any]]:
        """The column names and rows of one read, as :meth:`_query` reads them."""
        try:
            cursor = self.conn.execute(sql)
            return [d[0] for d in cursor.description], cursor.fetchall()
        except sqlite3.DatabaseError as exc:
            raise InputDataError(self._refused(exc)) from None

    def _refused(self, exc: sqlite3.DatabaseError) -> str:
        """What went wrong with a refused read or write, and what to do."""
        where = f"study database {self.path}"
        resume = "then run the same participant again: the study resumes where it stopped"
        if isinstance(exc, sqlite3.IntegrityError):
            return f"{where} refused the data ({exc}): give a new --db"
        if not isinstance(exc, sqlite3.OperationalError):
            return f"{where} is damaged ({exc}): restore it from a backup or give a new --db"
        if "readonly" in str(exc):
            return (
                f"{where} is read-only ({exc}): make it writable, or give a copy as --db; {resume}"
            )
        if "locked" in str(exc) or "busy" in str(exc):
            return (
                f"{where} stayed locked by another program for {self.lock_wait_s:g} s ({exc}): "
                f"close the program that is writing to it (a database browser?), {resume}"
            )
        return f"cannot write to {where} ({exc}): free the disk or fix the file, {resume}"

    # -- meta ---------------------------------------------------------------------------

    def meta(self) -> dict[str, str]:
        """Every meta key and value."""
        return dict(self._query("SELECT key, value FROM meta"))

    def bind_study(self, name: str, study_toml: str) -> None:
        """Record the study file in a new database; refuse a database of another study file."""
        meta = self.meta()
        if "study_toml" in meta:
            if meta["study_toml"] != study_toml:
                raise ConfigError(
                    f"{self.path} holds study {meta.get('name')!r} made from another version of "
                    "the study file: give a new --db, or run with the study file it was made from"
                )
            return
        rows = {
            "name": name,
            "study_toml": study_toml,
            "swarmpaint_version": __version__,
            "created_utc": now_utc(),
            "schema": str(SCHEMA_VERSION),
        }
        with self._transaction() as conn:
            conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", rows.items())

    # -- participants and sessions --------------------------------------------------------

    def claim(self, participant_id: str) -> None:
        """Mark the participant as run by this process until :meth:`release`; refuse while another
        live process runs them (two runs of one participant would fly the same trials).

        The mark is a ``meta`` row ``running:ID`` = ``host pid``. A mark whose process is gone (a
        run killed with SIGKILL) is taken over; one of another host cannot be checked from here.
        """
        key, me = f"running:{participant_id}", _this_process()
        with self._transaction() as conn:
            conn.execute("BEGIN IMMEDIATE")  # one claimer at a time reads and writes the mark
            rows = conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchall()
            holder = str(rows[0][0]) if rows else me
            host, _, pid = holder.rpartition(" ")
            if holder != me and host != socket.gethostname():
                raise InputDataError(
                    f"participant {participant_id} is being run on {host} (process {pid}) with "
                    f"{self.path}: let that run end there, or run it there again to take it over"
                )
            if holder != me and pid.isdigit() and _alive(int(pid)):
                raise InputDataError(
                    f"participant {participant_id} is being run by process {pid} with "
                    f"{self.path}: wait for it to end or stop it (kill -INT {pid}), then run "
                    "the same command again"
                )
            conn.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, me))

    def release(self, participant_id: str) -> None:
        """Remove this process's mark on the participant (a mark left behind is taken over)."""
        with contextlib.suppress(InputDataError), self._transaction() as conn:
            conn.execute(
                "DELETE FROM meta WHERE key = ? AND value = ?",
                (f"running:{participant_id}", _this_process()),
            )

    def participant(self, participant_id: str, simulated: bool = False) -> int:
        """The participant's ``order_index``, adding the participant (next index) if new."""
        check_participant_id(participant_id)
        rows = self._query("SELECT order_index FROM participant WHERE id = ?", (participant_id,))
        if rows:
            return int(rows[0][0])
        with self._transaction() as conn:
            (count,) = conn.execute("SELECT count(*) FROM participant").fetchone()
            conn.execute(
                "INSERT INTO participant (id, order_index, simulated, created_utc) "
                "VALUES (?, ?, ?, ?)",
                (participant_id, int(count), int(simulated), now_utc()),
            )
        return int(count)

    def registered(self, participant_id: str) -> bool:
        """Whether the participant has an order index already."""
        return bool(self._query("SELECT 1 FROM participant WHERE id = ?", (participant_id,)))

    def forget_unstarted(self, participant_id: str) -> bool:
        """Remove a participant with no trial and no answer, and their sessions (a run that
        failed to start: a mistyped id must not keep a row of the Latin square); whether it did."""
        with self._transaction() as conn:
            used = conn.execute(
                "SELECT (SELECT count(*) FROM trial WHERE participant_id = ?) + "
                "(SELECT count(*) FROM answer WHERE participant_id = ?)",
                (participant_id, participant_id),
            ).fetchone()[0]
            if used:
                return False
            conn.execute("DELETE FROM session WHERE participant_id = ?", (participant_id,))
            conn.execute("DELETE FROM participant WHERE id = ?", (participant_id,))
        return True

    def start_session(self, participant_id: str, recording: str | None = None) -> int:
        """A new ``running`` session; the participant's sessions left running are interrupted."""
        with self._transaction() as conn:
            conn.execute(
                "UPDATE session SET status = 'interrupted' "
                "WHERE participant_id = ? AND status = 'running'",
                (participant_id,),
            )
            cur = conn.execute(
                "INSERT INTO session (participant_id, started_utc, status, recording) "
                "VALUES (?, ?, 'running', ?)",
                (participant_id, now_utc(), recording),
            )
        return int(cur.lastrowid or 0)

    def end_session(self, session_id: int, status: str) -> None:
        """Mark a session ``finished`` or ``interrupted`` now."""
        with self._transaction() as conn:
            conn.execute(
                "UPDATE session SET status = ?, ended_utc = ? WHERE id = ?",
                (status, now_utc(), session_id),
            )

    def sessions(self, participant_id: str) -> list[tuple[int, str]]:
        """``(id, status)`` of the participant's sessions, oldest first."""
        rows = self._query(
            "SELECT id, status FROM session WHERE participant_id = ? ORDER BY id", (participant_id,)
        )
        return [(int(i), str(s)) for i, s in rows]

    # -- trials -------------------------------------------------------------------------

    def done_trials(self, participant_id: str) -> set[tuple[str, str, str, int]]:
        """``(condition, task, item, repetition)`` of every stored trial of the participant."""
        rows = self._query(
            "SELECT condition, task, item, repetition FROM trial WHERE participant_id = ?",
            (participant_id,),
        )
        return {(str(c), str(t), str(i), int(r)) for c, t, i, r in rows}

    def add_trial(self, session_id: int, trial: TrialRecord, keep_best: int) -> int:
        """Store a finished trial with its drones and streams in one transaction; its id."""
        bad = sorted(set(trial.streams) - set(STREAM_KINDS))
        if bad:
            raise InputDataError(
                f"unknown stream kind {bad[0]!r}; kinds: {', '.join(STREAM_KINDS)}"
            )
        with self._transaction() as conn:
            cur = conn.execute(
                "INSERT INTO trial (session_id, participant_id, condition, input, control_mode, "
                "shape_assist, task, item, repetition, time_s, max_error_m, mean_error_m, rmse_m, "
                "centroid_error_m, completed, kept, finished_utc) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 1, ?)",
                (
                    session_id, trial.participant_id, trial.condition, trial.input,
                    trial.control_mode, trial.shape_assist, trial.task, trial.item,
                    trial.repetition, trial.time_s, trial.max_error_m, trial.mean_error_m,
                    trial.rmse_m, trial.centroid_error_m, int(trial.completed), now_utc(),
                ),
            )  # fmt: skip
            trial_id = int(cur.lastrowid or 0)
            conn.executemany(
                "INSERT INTO trial_drone (trial_id, drone, error_m) VALUES (?, ?, ?)",
                [(trial_id, i, float(e)) for i, e in enumerate(trial.drone_errors_m)],
            )
            conn.executemany(
                "INSERT INTO trial_stream (trial_id, kind, points) VALUES (?, ?, ?)",
                [(trial_id, k, encode_points(p)) for k, p in trial.streams.items()],
            )
            _update_kept(conn, trial, keep_best)
        return trial_id

    def trials(self, participant_id: str | None = None) -> list[dict[str, Any]]:
        """Every stored trial (of one participant), as dicts of :data:`TRIAL_COLUMNS`."""
        sql = f"SELECT {', '.join(TRIAL_COLUMNS)} FROM trial"
        args: tuple[str, ...] = ()
        if participant_id is not None:
            sql, args = sql + " WHERE participant_id = ?", (participant_id,)
        rows = self._query(sql + " ORDER BY id", args)
        return [dict(zip(TRIAL_COLUMNS, r, strict=True)) for r in rows]

    def stream(self, trial_id: int, kind: str) -> FloatArray | None:
        """A stored stream ``(n, 4)`` of a trial, or None."""
        rows = self._query(
            "SELECT points FROM trial_stream WHERE trial_id = ? AND kind = ?", (trial_id, kind)
        )
        return decode_points(rows[0][0]) if rows else None

    # -- answers ------------------------------------------------------------------------

    def add_answers(
        self,
        participant_id: str,
        condition: str,
        rows: Sequence[tuple[str, str, Any, Any]],
        shared: Sequence[tuple[str, str, Any, Any]] = (),
    ) -> None:
        """Store answer rows ``(questionnaire, item, value, text)`` of ``condition``, and the
        ``shared`` rows under condition ``*`` (the preference and comments, after the last
        condition), in one transaction: a questionnaire is stored whole or not at all. A row
        answered again replaces the earlier one.
        """
        stamp = now_utc()
        with self._transaction() as conn:
            conn.executemany(
                "INSERT OR REPLACE INTO answer (participant_id, condition, questionnaire, item, "
                "value, text, answered_utc) VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(participant_id, condition, q, i, v, t, stamp) for q, i, v, t in rows]
                + [(participant_id, "*", q, i, v, t, stamp) for q, i, v, t in shared],
            )

    def answered(self, participant_id: str) -> set[tuple[str, str]]:
        """``(condition, questionnaire)`` pairs the participant has answered."""
        rows = self._query(
            "SELECT DISTINCT condition, questionnaire FROM answer WHERE participant_id = ?",
            (participant_id,),
        )
        return {(str(c), str(q)) for c, q in rows}


def _this_process() -> str:
    return f"{socket.gethostname()} {os.getpid()}"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this host is running."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return pid > 0
    return True


def _update_kept(conn: sqlite3.Connection, trial: TrialRecord, keep_best: int) -> None:
    """Recompute ``kept`` for the trial's group (module docstring)."""
    key = (trial.participant_id, trial.condition, trial.task, trial.item)
    where = "participant_id = ? AND condition = ? AND task = ? AND item = ?"
    if keep_best <= 0:
        conn.execute(f"UPDATE trial SET kept = 1 WHERE {where}", key)
        return
    rows = conn.execute(
        f"SELECT id, completed, mean_error_m, repetition FROM trial WHERE {where}", key
    ).fetchall()
    ranked = sorted(
        rows,
        key=lambda r: (not r[1], r[2] is None, r[2] if r[2] is not None else 0.0, r[3]),
    )
    kept = {int(r[0]) for r in ranked[:keep_best]}
    conn.executemany(
        "UPDATE trial SET kept = ? WHERE id = ?", [(int(int(r[0]) in kept), r[0]) for r in rows]
    )


EXPORTS = {
    "trials.csv": f"SELECT {', '.join(TRIAL_COLUMNS)} FROM trial ORDER BY id",
    "drones.csv": "SELECT d.trial_id, t.participant_id, t.condition, t.item, t.repetition, "
    "d.drone, d.error_m FROM trial_drone d JOIN trial t ON t.id = d.trial_id "
    "ORDER BY d.trial_id, d.drone",
    "answers.csv": "SELECT participant_id, condition, questionnaire, item, value, text, "
    "answered_utc FROM answer ORDER BY participant_id, answered_utc, condition, questionnaire, item",
}
"""The CSV files of :func:`export_csv` and the query of each."""


def export_csv(db_path: str | Path, out_dir: str | Path) -> list[Path]:
    """Write trials.csv, drones.csv and answers.csv of a study database to ``out_dir``."""
    check_input_file(db_path, "study database")
    out = check_output_dir(out_dir, "export folder")
    texts = {}
    with StudyDB(db_path, read_only=True) as db:  # every file read before any is written
        for name, query in EXPORTS.items():
            header, rows = db.table(query)
            buf = io.StringIO()
            writer = csv.writer(buf, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(rows)
            texts[name] = buf.getvalue()
    return [write_text(out / name, text, name) for name, text in texts.items()]
