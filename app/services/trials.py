"""Trials: uploading a file (stored once by content; the same file is the same trial), the
trial's view, whose state follows its processing job until that job has finished, and
re-processing a trial whose processing failed or was cancelled.

    add_trial(session, subject, stored, fmt, kind, file_name, max_attempts, owner_token_id=None)
    reprocess_trial(session, trial, max_attempts, owner_token_id=None) -> Job   (Conflict unless
                                                            the trial's processing has failed)
    trial_view(session, trial, subject_code, with_result=True) -> dict   (text made safe)
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from gaitlab.app.core.config import Settings
from gaitlab.app.core.errors import Conflict, NotFound
from gaitlab.app.core.storage import Storage, StoredFile
from gaitlab.app.core.text import safe_json
from gaitlab.app.db.models import Job, JobState, Subject, Trial, TrialState
from gaitlab.app.jobs.kinds import PROCESS_TRIAL, TrialJob
from gaitlab.pipeline.errors import UnsupportedFile
from gaitlab.pipeline.io.read import check_trial_file

TRIAL_KINDS = ("static", "walk")
_INVISIBLE = ("Cc", "Cf", "Cs", "Co", "Cn")  # control, format (bidi, zero-width), …
_BAD_NAME = re.compile(r"[/\\\x00-\x1f\x7f]")


def check_file_name(name: str | None) -> str:
    """A plain file name (no folders, no control, bidirectional-control or other invisible format
    characters, not '.'/'..'), else UnsupportedFile: a name like 'walk\u202egpj.c3d' would show
    reversed on the pages."""
    name = (name or "").strip()
    if any(unicodedata.category(ch) in _INVISIBLE for ch in name):
        raise UnsupportedFile(
            f"the file name {name[:80]!r} holds control or bidirectional-text "
            "characters; rename the file with plain characters"
        )
    if not name:
        return "upload"
    if _BAD_NAME.search(name) or name in (".", "..") or name.startswith("..") or len(name) > 255:
        raise UnsupportedFile(
            f"the file name {name[:80]!r} is not a plain file name; send the file's own name without folders"
        )
    return name


def store_upload(storage: Storage, source: BinaryIO, settings: Settings) -> tuple[StoredFile, str]:
    """Copy the upload into the store after checking its format (nothing is kept if it fails)."""
    fmt: list[str] = []

    def check(path: Path, size: int) -> None:
        fmt.append(check_trial_file(path, "the upload"))

    stored = storage.put_stream(source, max_bytes=settings.max_upload_bytes, check=check)
    return stored, fmt[0]


@dataclass(frozen=True)
class Upload:
    trial: Trial
    created: bool


def add_trial(
    session: Session,
    subject: Subject,
    stored: StoredFile,
    fmt: str,
    kind: str,
    file_name: str,
    max_attempts: int,
    *,
    owner_token_id: int | None = None,
) -> Upload:
    """The trial for this file: the existing one (same sha256), or a new one with its
    processing job queued (owned by `owner_token_id`), in one transaction."""
    existing = session.scalar(select(Trial).where(Trial.sha256 == stored.sha256))
    if existing is None:
        trial = Trial(
            subject_id=subject.id,
            sha256=stored.sha256,
            kind=kind,
            file_name=file_name,
            size_bytes=stored.size_bytes,
            file_format=fmt,
            state=TrialState.queued,
        )
        try:
            with session.begin_nested():
                session.add(trial)
        except IntegrityError:  # the same file, uploaded at the same moment: its row is there
            existing = session.scalars(select(Trial).where(Trial.sha256 == stored.sha256)).one()
        else:
            job, _ = PROCESS_TRIAL.enqueue(
                session, TrialJob(trial_id=trial.id), max_attempts=max_attempts, owner_token_id=owner_token_id
            )
            trial.job_id = job.id
            return Upload(trial, True)
    if existing.subject_id != subject.id:
        raise Conflict(
            f"this file was uploaded before as trial {existing.id} of another subject; "
            "a trial belongs to one subject"
        )
    return Upload(existing, False)


def reprocess_trial(
    session: Session, trial: Trial, max_attempts: int, *, owner_token_id: int | None = None
) -> Job:
    """Queue the trial's processing again when it has failed (or was cancelled); the trial is
    queued again with its error cleared. Conflict while it is queued, running or processed."""
    state, _ = trial_state(session, trial)
    if state != TrialState.failed.value:
        raise Conflict(
            f"trial {trial.id} is {state}; only a trial whose processing failed or was "
            "cancelled can be processed again"
        )
    job, _ = PROCESS_TRIAL.enqueue(
        session, TrialJob(trial_id=trial.id), max_attempts=max_attempts, owner_token_id=owner_token_id
    )
    trial.job_id, trial.state, trial.error = job.id, TrialState.queued, None
    session.flush()
    return job


def failed_trials(session: Session, subject: Subject | None = None) -> list[Trial]:
    """Trials whose processing has finally failed (or was cancelled), oldest first."""
    query = select(Trial).where(Trial.state == TrialState.failed).order_by(Trial.id)
    if subject is not None:
        query = query.where(Trial.subject_id == subject.id)
    return list(session.scalars(query))


def trial_summary(result: dict[str, Any] | None) -> dict[str, Any] | None:
    """The small part of a gaitlab.trial.v1 document that lists and reports show (stored
    beside the full document, so that a report never loads the per-frame channels)."""
    if not result:
        return None
    return {
        "cycle": result.get("cycle"),
        "cycle_error": result.get("cycle_error"),
        "pelvis": result.get("pelvis"),
        "lab_axes": result.get("lab_axes"),
        "events": result.get("events"),
        "warnings": result.get("warnings", []),
    }


def get_trial(session: Session, trial_id: int) -> Trial:
    trial = session.get(Trial, trial_id)
    if trial is None:
        raise NotFound(f"no trial {trial_id}")
    return trial


def trial_state(session: Session, trial: Trial) -> tuple[str, str | None]:
    """The trial's state and error: final states as stored, else its job's."""
    if trial.state in (TrialState.processed, TrialState.failed) or trial.job_id is None:
        return trial.state.value, trial.error
    job = session.get(Job, trial.job_id)
    if job is None:
        return trial.state.value, trial.error
    mapping = {
        JobState.queued: "queued",
        JobState.running: "running",
        JobState.succeeded: "processed",
        JobState.failed: "failed",
    }
    return mapping[job.state], job.error if job.state == JobState.failed else None


def trial_view(
    session: Session, trial: Trial, subject_code: str, *, with_result: bool = True
) -> dict[str, Any]:
    """The trial as the API shows it; every string made safe (rows stored before the queue
    cleaned text may hold lone surrogates, which no JSON response can carry)."""
    state, error = trial_state(session, trial)
    view = {
        "trial_id": trial.id,
        "subject_id": subject_code,
        "sha256": trial.sha256,
        "kind": trial.kind,
        "file_name": trial.file_name,
        "size_bytes": trial.size_bytes,
        "format": trial.file_format,
        "state": state,
        "job_id": trial.job_id,
        "error": error,
    }
    if with_result:
        view["result"], view["provenance"] = trial.result, trial.provenance
    return safe_json(view)
