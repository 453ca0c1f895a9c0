"""Visits (a subject's sessions in the lab) and the edits and deletes of subjects, visits and trials
(service functions: the API routes and the pages both call these; no SQL for them elsewhere).

    create_visit / list_visits / get_visit / update_visit / delete_visit / visit_view
    file_date(storage, trial) -> date | None         the C3D's recording date (`c3d_date`, in-process, bounded)
    place_trial(session, subject, trial, visit_id, day)  the visit an uploaded trial belongs to
    edit_trial(session, trial, kind=, visit_id=, subject=)   move a trial (another visit/subject)
    delete_trial / delete_subject                     admin deletes, each leaving a `deletions` row
    subject_deletion / deletion_key / check_visit_empty   what a delete takes (its confirmation page)

Which visit an upload joins: the visit chosen at upload; else the visit of the file's own date
(a C3D's TRIAL:DATE and similar, `DATE_PARAMETERS`), created when the subject has none that day;
else the subject's latest visit; else a new visit dated the day of the upload.
A delete keeps its trail: the `deletions` row (who, when, what, each stored file's sha256) and the
audit log line; the files themselves stay in the content store.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, date, datetime
from typing import Any

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from gaitlab.app.core.errors import BadRequest, Conflict, NotFound
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.core.storage import Storage
from gaitlab.app.db.engine import Database
from gaitlab.app.db.models import Deletion, Fit, Subject, Trial, Visit, iso_utc
from gaitlab.app.services.c3d_date import c3d_date
from gaitlab.app.services.subjects import get_subject

LABEL_MAX, NOTES_MAX = 120, 4000


@dataclass(frozen=True)
class VisitFields:
    visit_date: date | None = None
    label: str | None = None
    notes: str | None = None


def _clean(fields: VisitFields) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if fields.visit_date is not None:
        if not date(1900, 1, 1) <= fields.visit_date <= date.today().replace(year=date.today().year + 1):
            raise BadRequest(f"the visit date {fields.visit_date} is not plausible")
        out["visit_date"] = fields.visit_date
    if fields.label is not None:
        out["label"] = fields.label.strip()[:LABEL_MAX]
    if fields.notes is not None:
        out["notes"] = fields.notes.strip()[:NOTES_MAX]
    return out


def create_visit(session: Session, subject: Subject, fields: VisitFields) -> Visit:
    values = _clean(fields)
    visit = Visit(
        subject_id=subject.id,
        visit_date=values.get("visit_date", _today()),
        label=values.get("label", ""),
        notes=values.get("notes", ""),
    )
    session.add(visit)
    session.flush()
    return visit


def list_visits(session: Session, subject: Subject) -> list[Visit]:
    """The subject's visits, oldest first (by date, then by creation)."""
    return list(
        session.scalars(
            select(Visit).where(Visit.subject_id == subject.id).order_by(Visit.visit_date, Visit.id)
        )
    )


def get_visit(session: Session, subject: Subject, visit_id: int) -> Visit:
    visit = session.get(Visit, visit_id)
    if visit is None or visit.subject_id != subject.id:
        raise NotFound(
            f"subject {subject.code!r} has no visit {visit_id}; "
            f"GET /subjects/{subject.code}/visits lists them"
        )
    return visit


def update_visit(session: Session, visit: Visit, fields: VisitFields) -> Visit:
    for key, value in _clean(fields).items():
        setattr(visit, key, value)
    session.flush()
    return visit


def visit_trial_counts(session: Session, subject: Subject) -> dict[int | None, int]:
    rows = session.execute(
        select(Trial.visit_id, func.count()).where(Trial.subject_id == subject.id).group_by(Trial.visit_id)
    ).all()
    return dict(rows)


def visit_view(visit: Visit, trial_count: int = 0) -> dict[str, Any]:
    return {
        "visit_id": visit.id,
        "date": visit.visit_date.isoformat(),
        "label": visit.label,
        "notes": visit.notes,
        "trial_count": trial_count,
        "created_at": iso_utc(visit.created_at),
    }


def visit_name(visit: Visit) -> str:
    """How pages and tables name a visit: its date and label."""
    return f"{visit.visit_date.isoformat()}{' · ' + visit.label if visit.label else ''}"


def check_visit_empty(session: Session, visit: Visit) -> None:
    """Conflict unless the visit has no trials (only an empty visit is deleted)."""
    count = session.scalar(select(func.count()).select_from(Trial).where(Trial.visit_id == visit.id))
    if count:
        raise Conflict(
            f"visit {visit.id} ({visit_name(visit)}) still has {count} trial(s); move "
            "them to another visit or delete them first"
        )


def delete_visit(
    session: Session, principal: Principal, subject: Subject, visit: Visit, via: str = "api"
) -> None:
    """Delete an empty visit (a visit with trials: Conflict; move or delete them first)."""
    check_visit_empty(session, visit)
    _record(
        session,
        principal,
        "visit",
        subject.code,
        {"visit_id": visit.id, "date": visit.visit_date.isoformat(), "label": visit.label},
        via,
    )
    session.delete(visit)
    session.flush()


# ------------------------------------------------------------------------ which visit a trial joins


def _today() -> date:
    return datetime.now(UTC).date()


def file_date(storage: Storage, trial: Trial) -> date | None:
    """The stored file's recording date (C3D only; a Nexus CSV export carries none), read in this
    process by `c3d_date`'s bounded pure-Python walk of the parameter section (no ezc3d, at most
    ~260 kB read; a malformed file gives None and its processing fails later, saying why)."""
    if trial.file_format != "c3d":
        return None
    return c3d_date(storage.path_for(trial.sha256))


def place_trial(
    session: Session, subject: Subject, trial: Trial, visit_id: int | None, day: date | None
) -> Visit:
    """Put a newly uploaded trial in its visit (module docstring's rule); a trial that has a
    visit already (the same file uploaded again) keeps it."""
    if trial.visit_id is not None:
        return session.get_one(Visit, trial.visit_id)
    visit = _visit_for(session, subject, visit_id, day)
    trial.visit_id = visit.id
    session.flush()
    return visit


def _visit_for(session: Session, subject: Subject, visit_id: int | None, day: date | None) -> Visit:
    if visit_id is not None:
        return get_visit(session, subject, visit_id)
    visits = list_visits(session, subject)
    if day is not None:
        same_day = [v for v in visits if v.visit_date == day]
        return same_day[-1] if same_day else create_visit(session, subject, VisitFields(day, "", ""))
    if visits:
        return visits[-1]
    return create_visit(session, subject, VisitFields(_today(), "", ""))


def check_visit(db: Database, subject: Subject, visit_id: int | None) -> None:
    """NotFound unless `visit_id` is None or one of the subject's visits (checked before an
    upload is stored)."""
    if visit_id is not None:
        with db.read() as session:
            get_visit(session, subject, visit_id)


def place_upload(db: Database, storage: Storage, code: str, trial_id: int, visit_id: int | None) -> int:
    """After an upload is stored: read its file's date (`file_date`), then place the trial in its
    visit; returns the visit's id."""
    with db.read() as session:
        trial = session.get_one(Trial, trial_id)
        day = None if trial.visit_id is not None or visit_id is not None else file_date(storage, trial)
    with db.write() as session:
        trial = session.get_one(Trial, trial_id)
        return place_trial(session, get_subject(session, code), trial, visit_id, day).id


# ------------------------------------------------------------------------ edits and deletes


def edit_trial(
    session: Session,
    trial: Trial,
    *,
    kind: str | None = None,
    visit_id: int | None = None,
    subject: Subject | None = None,
) -> Trial:
    """Change a trial's kind, its visit, or (uploaded to the wrong subject) its subject; moved to
    another subject it joins `visit_id` of that subject, else that subject's latest visit."""
    if kind is not None:
        if kind not in ("static", "walk"):
            raise BadRequest(f"kind must be static or walk, not {kind!r}")
        trial.kind = kind
    if subject is not None and subject.id != trial.subject_id:
        trial.subject_id = subject.id
        trial.visit_id = _visit_for(session, subject, visit_id, None).id
    elif visit_id is not None:
        owner = session.get_one(Subject, trial.subject_id)
        trial.visit_id = get_visit(session, owner, visit_id).id
    session.flush()
    return trial


def trial_record(trial: Trial) -> dict[str, Any]:
    return {
        "trial_id": trial.id,
        "sha256": trial.sha256,
        "file_name": trial.file_name,
        "kind": trial.kind,
        "visit_id": trial.visit_id,
    }


def delete_trial(session: Session, principal: Principal, trial: Trial, via: str = "api") -> None:
    subject = session.get_one(Subject, trial.subject_id)
    _record(session, principal, "trial", subject.code, trial_record(trial), via)
    session.delete(trial)
    session.flush()


def subject_deletion(session: Session, subject: Subject) -> dict[str, Any]:
    """What deleting the subject takes with it (its trials with their files' sha256, fits, visits):
    the confirmation page shows it, `delete_subject` records it."""
    trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)))
    fits = list(session.scalars(select(Fit.id).where(Fit.subject_id == subject.id).order_by(Fit.id)))
    counts = visit_trial_counts(session, subject)
    return {
        "trials": [trial_record(t) for t in trials],
        "fit_ids": fits,
        "visits": [visit_view(v, counts.get(v.id, 0)) for v in list_visits(session, subject)],
        "height_m": subject.height_m,
        "mass_kg": subject.mass_kg,
    }


def deletion_key(detail: dict[str, Any]) -> str:
    """The records a subject's deletion covers, as one string ("t1,2;f3;v4,5"): the confirmation
    page sends it back, so a delete confirmed for N trials never deletes a trial added since."""
    parts = (
        ("t", [t["trial_id"] for t in detail["trials"]]),
        ("f", detail["fit_ids"]),
        ("v", [v["visit_id"] for v in detail["visits"]]),
    )
    return ";".join(tag + ",".join(str(i) for i in ids) for tag, ids in parts)


def delete_subject(
    session: Session, principal: Principal, code: str, via: str = "api", expected_key: str | None = None
) -> dict[str, Any]:
    """Delete a subject with its visits, trials, fits and stored reports; returns the trail. With
    `expected_key` (the confirmation page's `deletion_key`), Conflict if the records have changed."""
    subject = get_subject(session, code)
    detail = subject_deletion(session, subject)
    if expected_key is not None and deletion_key(detail) != expected_key:
        raise Conflict(
            f"subject {code}'s trials, fits or visits changed since the confirmation page was "
            "shown; nothing was deleted: open the delete page again and check what it lists"
        )
    _record(session, principal, "subject", subject.code, detail, via)
    session.execute(delete(Trial).where(Trial.subject_id == subject.id))
    session.execute(delete(Visit).where(Visit.subject_id == subject.id))
    session.delete(subject)  # fits and stored reports go with it (ON DELETE CASCADE)
    session.flush()
    return detail


def _record(
    session: Session, principal: Principal, kind: str, code: str, detail: dict[str, Any], via: str
) -> None:
    session.add(
        Deletion(
            kind=kind,
            subject_code=code,
            detail=detail,
            token_id=principal.token_id,
            role=principal.role.value,
        )
    )
    hashes = ",".join(t["sha256"] for t in detail.get("trials", [])) or detail.get("sha256", "")
    audit(
        principal,
        f"{kind}.delete",
        via=via,
        subject=code,
        sha256=hashes or "-",
        **{k: v for k, v in detail.items() if k in ("trial_id", "visit_id")},
    )


def list_deletions(session: Session, limit: int = 200) -> list[Deletion]:
    return list(session.scalars(select(Deletion).order_by(Deletion.id.desc()).limit(limit)))
