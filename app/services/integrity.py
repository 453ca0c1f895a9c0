"""The stored files and their rows, reconciled (the start-up sweep of `serve` and `gaitlab
check-integrity`).

    startup_sweep(settings, db)        temporary `.upload-*` files of interrupted uploads removed;
                                       orphan files (no trial row) older than ORPHAN_AGE_S removed
    check(settings, db, rehash=True)   every trial's file present and matching its sha256; orphan
                                       files; trials whose state disagrees with their job's
                                       (a trial "queued" or "running" whose job has finished)

An orphan is a stored file no trial refers to: the upload's database write failed after the file
was stored. (Files of trials an admin deleted are kept on purpose: their `deletions` row names
them; they are not orphans.) It is removed only once older than ORPHAN_AGE_S, because an
upload in flight stores its file a moment before its row is committed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select

from gaitlab.app.core.config import Settings
from gaitlab.app.core.storage import Storage, storage_for
from gaitlab.app.db.engine import Database
from gaitlab.app.db.models import Deletion, Job, JobState, Trial, TrialState

ORPHAN_AGE_S = 3600.0


@dataclass
class Sweep:
    temp_files: list[str] = field(default_factory=list)
    orphans_removed: list[str] = field(default_factory=list)


@dataclass
class Report:
    """What `check` found. `clean` when nothing is missing, corrupt or inconsistent."""

    trials: int = 0
    files: int = 0
    rehashed: int = 0
    missing: list[dict[str, Any]] = field(default_factory=list)  # a trial without its file
    corrupt: list[dict[str, Any]] = field(default_factory=list)  # content no longer matches sha256
    orphans: list[str] = field(default_factory=list)  # a file without a trial
    orphans_removed: list[str] = field(default_factory=list)
    state_mismatches: list[dict[str, Any]] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        return not (
            self.missing
            or self.corrupt
            or self.state_mismatches
            or set(self.orphans) - set(self.orphans_removed)
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "clean": self.clean,
            "trials": self.trials,
            "files": self.files,
            "rehashed": self.rehashed,
            "missing": self.missing,
            "corrupt": self.corrupt,
            "orphans": self.orphans,
            "orphans_removed": self.orphans_removed,
            "state_mismatches": self.state_mismatches,
        }


def _trial_hashes(db: Database) -> dict[str, int]:
    with db.read() as session:
        return {sha: trial_id for trial_id, sha in session.execute(select(Trial.id, Trial.sha256))}


def _deleted_hashes(db: Database) -> set[str]:
    """Files of trials an admin deleted: kept on purpose (their `deletions` row names them)."""
    kept: set[str] = set()
    with db.read() as session:
        for (detail,) in session.execute(select(Deletion.detail)):
            kept.update(t["sha256"] for t in (detail or {}).get("trials", []) if "sha256" in t)
            if (detail or {}).get("sha256"):
                kept.add(detail["sha256"])
    return kept


def _old_orphans(storage: Storage, known: dict[str, int] | set[str], min_age_s: float) -> list[str]:
    now = time.time()
    return [sha for sha, mtime in storage.stored_hashes() if sha not in known and now - mtime >= min_age_s]


def startup_sweep(settings: Settings, db: Database) -> Sweep:
    """Before the API takes requests: remove temporary files and old orphan files."""
    storage = storage_for(settings)
    sweep = Sweep(temp_files=storage.sweep_temp_files())
    referenced = set(_trial_hashes(db)) | _deleted_hashes(db)
    for sha in _old_orphans(storage, referenced, ORPHAN_AGE_S):
        storage.delete(sha)
        sweep.orphans_removed.append(sha)
    return sweep


def check(
    settings: Settings,
    db: Database,
    *,
    rehash: bool = True,
    remove_orphans: bool = False,
    orphan_age_s: float = ORPHAN_AGE_S,
) -> Report:
    """Re-hash every stored file a trial refers to and report what does not add up."""
    storage = storage_for(settings)
    known = _trial_hashes(db)
    report = Report(trials=len(known))
    stored = dict(storage.stored_hashes())
    report.files = len(stored)
    for sha, trial_id in sorted(known.items(), key=lambda item: item[1]):
        if sha not in stored:
            report.missing.append({"trial_id": trial_id, "sha256": sha})
            continue
        if rehash:
            report.rehashed += 1
            actual = storage.rehash(sha)
            if actual != sha:
                report.corrupt.append({"trial_id": trial_id, "sha256": sha, "actual": actual})
    referenced = set(known) | _deleted_hashes(db)
    report.orphans = sorted(set(stored) - referenced)
    if remove_orphans:
        for sha in _old_orphans(storage, referenced, orphan_age_s):
            storage.delete(sha)
            report.orphans_removed.append(sha)
    report.state_mismatches = _state_mismatches(db)
    return report


def _state_mismatches(db: Database) -> list[dict[str, Any]]:
    """Trials still 'queued'/'running' whose processing job has finished, and trials marked
    processed without a result: states that would lie on the pages."""
    out = []
    with db.read() as session:
        rows = session.execute(
            select(Trial.id, Trial.state, Trial.result.is_(None), Job.state).join(
                Job, Job.id == Trial.job_id, isouter=True
            )
        ).all()
    for trial_id, state, no_result, job_state in rows:
        finished = job_state in (JobState.succeeded, JobState.failed)
        if state in (TrialState.queued, TrialState.running) and finished:
            out.append({"trial_id": trial_id, "trial_state": state.value, "job_state": job_state.value})
        elif state is TrialState.processed and no_result:
            out.append({"trial_id": trial_id, "trial_state": state.value, "problem": "no result"})
    return out
