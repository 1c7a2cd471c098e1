"""``swarmpaint study``: run a user study, a simulated demo of one, export and report (issue 11).

- ``study run --study FILE.toml --participant P07 [--db FILE.sqlite] [--simulate] [--headless]``:
  one participant's session (or the rest of it: a session cut short resumes); the database
  defaults to the study file's name with ``.sqlite``, beside it;
- ``study demo --out DIR [--participants 6]``: the bundled study of paper IV with simulated
  participants, headless, then the report;
- ``study export DB --out DIR``: trials.csv, drones.csv and answers.csv;
- ``study report DB --out DIR``: the tables, figures and statistics (docs/study-report.md).

docs/user-study.md walks through a session.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from swarmpaint import config
from swarmpaint.config import number_type
from swarmpaint.files import check_input_file, check_output_dir, check_output_file, write_text


def register(sub: Any) -> None:
    """Add the ``study`` sub-command and its own sub-commands."""
    p = sub.add_parser("study", help="user studies: run sessions, a simulated demo, export, report")
    own = p.add_subparsers(dest="study_command", metavar="STUDY_COMMAND", required=True)
    run = own.add_parser("run", help="run (or resume) one participant's session")
    run.add_argument("--study", required=True, metavar="FILE", help="the study file (TOML)")
    run.add_argument(
        "--participant", required=True, metavar="ID", help="participant code, e.g. P07"
    )
    run.add_argument("--db", metavar="FILE", help="study database (default: beside the study file)")
    run.add_argument(
        "--simulate", action="store_true", help="a simulated participant gives the input"
    )
    run.add_argument(
        "--headless", action="store_true", help="no screen, simulator time (needs --simulate)"
    )
    run.add_argument("--config", metavar="FILE", help="TOML configuration file")
    run.add_argument("--port", type=number_type(int, 0, 65535), help="HTTP port (default: ui.port)")
    run.add_argument(
        "--camera", type=_camera, default="0", metavar="N|VIDEO", help="webcam index or video file"
    )
    run.set_defaults(func=_run)
    demo = own.add_parser(
        "demo", help="a simulated study of the paper's study file, with its report"
    )
    demo.add_argument(
        "--out", required=True, metavar="DIR", help="folder for the database and report"
    )
    demo.add_argument(
        "--participants", type=number_type(int, 1, 100), default=6, metavar="N", help="default 6"
    )
    demo.add_argument(
        "--jobs",
        type=number_type(int, 1, 64),
        metavar="N",
        help="participants run at a time (default: one per CPU core)",
    )
    demo.add_argument("--config", metavar="FILE", help="TOML configuration file")
    demo.set_defaults(func=_demo)
    for name, what in (
        ("export", "write the database's tables as CSV"),
        ("report", "write the study report"),
    ):
        q = own.add_parser(name, help=what)
        q.add_argument("db", metavar="DB", help="study database (.sqlite)")
        q.add_argument("--out", required=True, metavar="DIR", help="output folder")
        q.set_defaults(func=_export if name == "export" else _report)


def default_db(study_path: str | Path) -> Path:
    """The database of a study file: its name with ``.sqlite``, beside it."""
    return Path(study_path).with_suffix(".sqlite")


def _camera(text: str) -> int | str:
    """``--camera``, checked as ``swarmpaint run`` checks it (a refusal is a usage error)."""
    from swarmpaint.app.commands.run import camera_arg

    return camera_arg(text)


def _run(args: argparse.Namespace) -> int:
    from swarmpaint.app.study_runs import run_participant
    from swarmpaint.study.db import check_participant_id
    from swarmpaint.study.studyfile import load_study

    check_participant_id(args.participant)
    cfg = config.load(args.config)
    study = load_study(args.study, cfg)
    db = check_output_file(args.db or default_db(args.study), "study database")
    outcome = run_participant(
        study, db, args.participant, cfg, simulate=args.simulate, headless=args.headless,
        port=args.port, camera=args.camera, announce=print,
    )  # fmt: skip
    how = f"stopped by {outcome.stopped_by}" if outcome.stopped_by else "finished"
    print(
        f"{how}: {outcome.trials_stored} trials stored this session, {outcome.trials_left} left; "
        f"database {db}"
    )
    return 130 if outcome.stopped_by else 0


def _demo(args: argparse.Namespace) -> int:
    from swarmpaint.app.study_runs import run_simulated_study
    from swarmpaint.study.report import write_report
    from swarmpaint.study.studyfile import bundled_study_text

    config.load(args.config)  # a bad configuration is named here, not by every participant
    out = check_output_dir(args.out, "demo folder")
    db = check_output_file(out / "paper.sqlite", "study database")
    study_file = out / "paper.toml"
    if not study_file.exists():  # a demo stopped part-way resumes with the file it began with
        write_text(study_file, bundled_study_text(), "study file")
    ids = [f"S{k:02d}" for k in range(1, args.participants + 1)]
    jobs = args.jobs or min(len(ids), os.cpu_count() or 1)
    print(f"{len(ids)} simulated participants of {study_file}, {jobs} at a time")
    status = run_simulated_study(
        study_file, db, ids, jobs=jobs, config_path=args.config, announce=print
    )
    if status != 0:
        print(f"stopped (status {status}); run the same command again to resume")
        return status
    for path in write_report(db, out / "report"):
        print(f"wrote {path}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from swarmpaint.errors import InputDataError
    from swarmpaint.study.db import export_csv

    check_input_file(args.db, "study database", InputDataError)
    for path in export_csv(args.db, args.out):
        print(f"wrote {path}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from swarmpaint.errors import InputDataError
    from swarmpaint.study.report import write_report

    check_input_file(args.db, "study database", InputDataError)
    check_output_dir(args.out, "report folder")
    for path in write_report(Path(args.db), Path(args.out)):
        print(f"wrote {path}")
    return 0
