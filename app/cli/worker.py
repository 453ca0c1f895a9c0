"""`gaitlab worker [--concurrency N]`: N worker processes serving the job queue until SIGTERM.
Started by `serve` (which sets GAITLAB_PARENT_PID), it stops cleanly when `serve` dies."""

from __future__ import annotations

import argparse
import logging
import os
import signal

from gaitlab.app.core.config import load_settings
from gaitlab.app.db.setup import open_database
from gaitlab.app.jobs.worker import run_worker, supervise
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.isolation import die_with_parent

PARENT_PID_ENV = "GAITLAB_PARENT_PID"


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab worker`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.add_argument(
        "--concurrency", type=int, default=1, metavar="N", help="worker processes (default 1)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 1 <= args.concurrency <= 64:
        raise GaitlabError("--concurrency must be between 1 and 64")
    if os.environ.get(PARENT_PID_ENV) == str(os.getppid()):
        die_with_parent(signal.SIGTERM)  # a clean stop if `serve` dies without stopping us
    settings = load_settings()
    open_database(settings).dispose()
    logging.getLogger("gaitlab").setLevel(logging.INFO)
    if args.concurrency == 1:
        run_worker(settings)
        return 0
    return supervise(settings, args.concurrency)
