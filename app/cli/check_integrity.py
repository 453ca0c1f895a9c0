"""`gaitlab check-integrity [--no-rehash] [--remove-orphans] [--json]`: re-hash every stored file a
trial refers to and report missing or corrupt files, orphan files (no trial) and trials whose state
disagrees with their processing job's. Exit 0 when clean, 1 when something was found."""

from __future__ import annotations

import argparse
import json

from gaitlab.app.core.config import load_settings
from gaitlab.app.db.setup import open_database
from gaitlab.app.services.integrity import ORPHAN_AGE_S, check


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab check-integrity`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.add_argument(
        "--no-rehash", action="store_true", help="only check that each file is present (fast)"
    )
    parser.add_argument(
        "--remove-orphans",
        action="store_true",
        help=f"delete files no trial refers to, once older than {ORPHAN_AGE_S:g} s",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    settings = load_settings()
    db = open_database(settings)
    try:
        report = check(settings, db, rehash=not args.no_rehash, remove_orphans=args.remove_orphans)
    finally:
        db.dispose()
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(
            f"{report.trials} trial(s), {report.files} stored file(s), {report.rehashed} re-hashed: "
            f"{len(report.missing)} missing, {len(report.corrupt)} corrupt, "
            f"{len(report.orphans)} orphan(s) ({len(report.orphans_removed)} removed), "
            f"{len(report.state_mismatches)} state mismatch(es)"
        )
        for item in report.missing:
            print(f"missing: trial {item['trial_id']} sha256 {item['sha256']}")
        for item in report.corrupt:
            print(f"corrupt: trial {item['trial_id']} sha256 {item['sha256']} (now {item['actual']})")
        for sha in report.orphans:
            print(f"orphan{' (removed)' if sha in report.orphans_removed else ''}: {sha}")
        for item in report.state_mismatches:
            print(
                f"state: trial {item['trial_id']} is {item['trial_state']} but "
                f"{item.get('problem') or 'its job is ' + item['job_state']}"
            )
    return 0 if report.clean else 1
