"""`gaitlab reprocess TRIAL_ID… | --failed [--subject CODE]`: queue the processing of trials again
whose processing failed or was cancelled (on the database in DATABASE_URL / GAITLAB_DATA_DIR; a
running worker picks the jobs up). Prints one line per trial: `trial ID: job JOB queued`.
Exit 2 when a trial does not exist or has not failed (it is queued, running or processed)."""

from __future__ import annotations

import argparse

from gaitlab.app.core.config import load_settings
from gaitlab.app.db.setup import open_database
from gaitlab.app.services.subjects import get_subject
from gaitlab.app.services.trials import failed_trials, get_trial, reprocess_trial
from gaitlab.pipeline.errors import GaitlabError


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab reprocess`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.add_argument(
        "trial_ids",
        nargs="*",
        type=int,
        metavar="TRIAL_ID",
        help="the trials to process again (or --failed for every failed one)",
    )
    parser.add_argument(
        "--failed", action="store_true", help="every trial whose processing failed or was cancelled"
    )
    parser.add_argument("--subject", metavar="CODE", help="with --failed: this subject's only")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if bool(args.trial_ids) == bool(args.failed):
        raise GaitlabError("give trial ids or --failed (not both)")
    if args.subject and not args.failed:
        raise GaitlabError("--subject goes with --failed")
    settings = load_settings()
    db = open_database(settings)
    try:
        with db.write() as session:  # all or nothing
            if args.failed:
                subject = get_subject(session, args.subject) if args.subject else None
                trials = failed_trials(session, subject)
            else:
                trials = [get_trial(session, trial_id) for trial_id in args.trial_ids]
            jobs = [(trial.id, reprocess_trial(session, trial, settings.max_attempts).id) for trial in trials]
        for trial_id, job_id in jobs:
            print(f"trial {trial_id}: job {job_id} queued")
        if not jobs:
            print("no failed trials")
        return 0
    finally:
        db.dispose()
