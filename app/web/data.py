"""What the pages read from the database, shaped for the templates (all of the pages' SQL is here).

The report numbers come from the stored documents themselves (trial.v1 results, fit.v1 documents),
the same documents `GET /trials/{id}`, `GET /fits/{id}` and the JSON reports serve, so a page and the
JSON always show the same numbers.
"""
from __future__ import annotations

from functools import lru_cache

from sqlalchemy import func, select, true
from sqlalchemy.orm import Session

from gaitlab.app.db.models import Fit, Job, JobState, Subject, Token, Trial, TrialState
from gaitlab.app.core.errors import BadRequest
from gaitlab.app.core.security import Principal, principal_from_token
from gaitlab.app.web import cohort_view, fit_view, normal_sets, trial_view
from gaitlab.app.web.charts import stick_strip
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.normative.sets import NormativeSet, installed_sets, load_normative_set

DEFAULT_NORMAL = "winter-biomac"
LIVE = (JobState.queued, JobState.running)


def principal_for_token_id(session: Session, token_id: int) -> Principal | None:
    token = session.get(Token, token_id)
    if token is None or token.revoked_at is not None:
        return None
    return Principal(token.id, token.role, token.name)


def principal_for_secret(session: Session, secret: str) -> Principal | None:
    return principal_from_token(session, secret) if secret else None


def _live_fit_jobs(session: Session) -> dict[int, list[dict]]:
    """Queued/running fit jobs by subject id (few at a time, so filtered in Python: JSON payloads)."""
    by_subject: dict[int, list[dict]] = {}
    for job in session.scalars(select(Job).where(Job.kind == "fit", Job.state.in_(LIVE))):
        subject_id = (job.payload or {}).get("subject_id")
        by_subject.setdefault(subject_id, []).append(
            {"id": job.id, "kind": job.kind, "state": job.state.value, "progress": job.progress})
    return by_subject


def subject_listing(session: Session, q: str, limit: int) -> dict:
    """Subjects whose code contains `q` (case-blind), ordered by code, with trial states and fits.

    Three queries whatever the number of subjects: the subjects, trial counts grouped by
    (subject, state), fit counts grouped by subject."""
    where = Subject.code.ilike(f"%{_escape_like(q)}%", escape="\\") if q else true()
    total = session.scalar(select(func.count()).select_from(Subject).where(where))
    rows = session.execute(select(Subject.id, Subject.code, Subject.height_m, Subject.mass_kg)
                           .where(where).order_by(Subject.code).limit(limit)).all()
    ids = [row.id for row in rows]
    states: dict[int, dict[str, int]] = {}
    fits: dict[int, int] = {}
    if ids:
        for subject_id, state, count in session.execute(
                select(Trial.subject_id, Trial.state, func.count()).where(Trial.subject_id.in_(ids))
                .group_by(Trial.subject_id, Trial.state)):
            states.setdefault(subject_id, {})[state.value] = count
        fits = dict(session.execute(select(Fit.subject_id, func.count()).where(Fit.subject_id.in_(ids))
                                    .group_by(Fit.subject_id)).all())
    jobs = _live_fit_jobs(session)
    order = [s.value for s in TrialState]
    subjects = [{"code": row.code, "height_m": row.height_m, "mass_kg": row.mass_kg,
                 "trial_states": sorted(states.get(row.id, {}).items(), key=lambda kv: order.index(kv[0])),
                 "fits": fits.get(row.id, 0), "jobs": jobs.get(row.id, [])} for row in rows]
    return {"subjects": subjects, "total": total}


def _escape_like(text: str) -> str:
    return text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")


def normal_set(key: str, data_dir) -> NormativeSet | None:
    if key == "none":
        return None
    try:
        if key.startswith(normal_sets.PREFIX):
            return normal_sets.load_lab_set(data_dir, key)
        return _builtin_set(key)
    except GaitlabError:
        return None


@lru_cache(maxsize=16)
def _builtin_set(key: str) -> NormativeSet:
    """Shipped and ../shared sets, read once per process (the Schwartz .xls takes ~0.1 s)."""
    return load_normative_set(key)


@lru_cache(maxsize=1)
def installed_set_keys() -> tuple[str, ...]:
    return tuple(installed_sets())


def _group(charts: list[dict]) -> list[dict]:
    groups: dict[str, list[dict]] = {}
    for chart in charts:
        groups.setdefault(chart["group"], []).append(chart)
    return [{"name": name, "charts": items} for name, items in groups.items()]


def subject_report_context(session: Session, code: str, trial_id: int | None, fit_id: int | None,
                           normal_key: str, data_dir) -> dict | None:
    """Everything the subject report template shows, or None when there is no such subject."""
    subject = session.scalar(select(Subject).where(Subject.code == code))
    if subject is None:
        return None
    trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)))
    walks = [t for t in trials if t.kind == "walk" and t.state == TrialState.processed and t.result]
    latest_fit = session.scalar(select(Fit).where(Fit.subject_id == subject.id).order_by(Fit.id.desc()).limit(1))
    fitted_sha = (latest_fit.document or {}).get("trial_sha256") if latest_fit else None
    chosen = next((t for t in walks if t.id == trial_id), None) or _default_trial(walks, fitted_sha)
    normal = normal_set(normal_key, data_dir)
    documents = [t.result for t in walks]
    context = {"subject": subject, "trials": trials, "trial": chosen, "normal": normal,
               "normal_key": normal_key if normal or normal_key == "none" else DEFAULT_NORMAL,
               "normal_keys": [*installed_set_keys(), *normal_sets.lab_set_keys(data_dir)], "band_count": sum(1 for d in documents if d.get("normalised")),
               "ts": trial_view.temporal_spatial(chosen.result) if chosen else None,
               "trial_charts": _group(trial_view.trial_charts(chosen.result, documents, normal)) if chosen else [],
               "jobs": [job for job in _live_fit_jobs(session).get(subject.id, [])]
               + [{"id": t.job_id, "kind": "process", "state": t.state.value, "progress": None}
                  for t in trials if t.job_id and t.state in (TrialState.queued, TrialState.running)]}
    context.update(_fit_context(session, subject.id, fit_id))
    return context


def _default_trial(walks: list[Trial], fitted_sha: str | None) -> Trial | None:
    """The trial of the latest fit, else the latest trial with a half cycle, else the latest."""
    fitted = [t for t in walks if fitted_sha and fitted_sha in (t.sha256, (t.result.get("source") or {}).get("sha256"))]
    if fitted:
        return fitted[-1]
    with_cycle = [t for t in walks if t.result.get("normalised")]
    return (with_cycle or walks or [None])[-1]


def _fit_context(session: Session, subject_id: int, fit_id: int | None) -> dict:
    fits = list(session.scalars(select(Fit).where(Fit.subject_id == subject_id).order_by(Fit.id)))
    row = next((f for f in fits if f.id == fit_id), None) or (fits[-1] if fits else None)
    if row is None:
        return {"fit": None, "fits": [], "fit_row": None}
    fit = row.document
    events, disc_rows = fit_view.discontinuity_table(fit)
    return {"fit": fit, "fits": fits, "fit_row": row, "phases": fit.get("phases") or [],
            "fit_charts": _group(fit_view.fit_charts(fit)), "rms_rows": fit_view.rms_table(fit),
            "events": events, "disc_rows": disc_rows, "fractions": fit_view.sd_fractions(fit),
            "strip": stick_strip("Model (solid) against the experimental joint centres (dotted), equal time steps",
                                 fit_view.stick_frames(fit), chart_id="stick-strip")}


def upload_context(session: Session, code: str) -> dict | None:
    subject = session.scalar(select(Subject).where(Subject.code == code))
    if subject is None:
        return None
    trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)))
    return {"subject": subject, "trials": trials}


def cohort_context(session: Session) -> dict:
    """Each subject's latest fit → the cohort tables and scatter plots."""
    latest = (select(Fit.subject_id, func.max(Fit.id).label("fit_id")).group_by(Fit.subject_id).subquery())
    rows = session.execute(select(Subject.code, Subject.height_m, Subject.mass_kg, Fit.document)
                           .join(latest, latest.c.subject_id == Subject.id)
                           .join(Fit, Fit.id == latest.c.fit_id).order_by(Subject.code)).all()
    table = cohort_view.cohort_rows([(r.code, r.height_m, r.mass_kg, r.document) for r in rows])
    return {"rows": table, "means": cohort_view.means(table), "groups": cohort_view.GROUPS,
            "table_6_2": cohort_view.table_6_2(table), "correlations": cohort_view.correlations(table),
            "source_note": "Statistics computed by the page with scipy.stats from the stored fit documents."}


def job_view(session: Session, job_id: int) -> dict | None:
    job = session.get(Job, job_id)
    if job is None:
        return None
    view = {"id": job.id, "kind": job.kind, "state": job.state.value, "attempts": job.attempts,
            "progress": job.progress, "error": job.error, "subject_code": None,
            "fit_id": (job.result or {}).get("fit_id") if isinstance(job.result, dict) else None}
    subject_id = (job.payload or {}).get("subject_id")
    if subject_id is None and (job.payload or {}).get("trial_id") is not None:
        trial = session.get(Trial, job.payload["trial_id"])
        subject_id = trial.subject_id if trial else None
    if subject_id is not None:
        subject = session.get(Subject, subject_id)
        view["subject_code"] = subject.code if subject else None
    return view


def store_upload(app, code: str, upload, kind: str) -> int:
    """Store an uploaded trial through the service's own functions (the API's code path: format
    checked from the content, size limit, content-addressed store, trial row + processing job)."""
    from gaitlab.app.core.storage import storage_for
    from gaitlab.app.services.subjects import get_subject
    from gaitlab.app.services.trials import add_trial, check_file_name, store_upload as store_file
    if kind not in ("walk", "static"):
        raise BadRequest("kind must be walk or static")
    if upload is None or not hasattr(upload, "file"):
        raise BadRequest("choose a C3D or Vicon CSV file to upload")
    settings, db = app.state.settings, app.state.db
    with db.read() as session:
        subject = get_subject(session, code)
    name = check_file_name(upload.filename)
    stored, fmt = store_file(storage_for(settings), upload.file, settings)
    with db.write() as session:
        return add_trial(session, subject, stored, fmt, kind, name, settings.max_attempts).trial.id


def request_fit(app, code: str, model: str, trial_id: int | None) -> int:
    """Queue a fit through the service's own function (idempotent: the same inputs, the same job)."""
    from gaitlab.app.services.fits import request_fit as service_request_fit
    from gaitlab.app.core.storage import storage_for
    from gaitlab.app.services.subjects import get_subject
    if model not in ("sum", "continuous"):
        raise BadRequest("model must be sum or continuous")
    settings = app.state.settings
    with app.state.db.write() as session:
        subject = get_subject(session, code)
        job, _ = service_request_fit(session, storage_for(settings), subject, model=model,
                                     trial_id=trial_id, seed=0, max_attempts=settings.max_attempts)
        return job.id
