"""What the pages read from the database, shaped for the templates (all of the pages' SQL is here).

The report numbers come from the stored documents themselves (trial.v1 results, fit.v1 documents),
the same documents `GET /trials/{id}`, `GET /fits/{id}` and the JSON reports serve, so a page and the
JSON always show the same numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import date
from functools import lru_cache
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from sqlalchemy import func, select, true
from sqlalchemy.orm import Session
from starlette.datastructures import UploadFile

from gaitlab.app.core.errors import BadRequest
from gaitlab.app.core.security import Principal, principal_from_token
from gaitlab.app.core.storage import storage_for
from gaitlab.app.db.models import Fit, Job, JobState, Subject, Token, Trial, TrialState
from gaitlab.app.services.fits import request_fit as service_request_fit
from gaitlab.app.services.reports import subject_report_version
from gaitlab.app.services.subjects import get_subject
from gaitlab.app.services.trials import add_trial, check_file_name
from gaitlab.app.services.trials import store_upload as store_file
from gaitlab.app.services.visits import check_visit, list_visits, place_upload, visit_name
from gaitlab.app.web import clinical_view, cohort_view, fit_view, normal_sets, trial_view
from gaitlab.app.web.charts import stick_strip
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import cohort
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


def _live_fit_jobs(session: Session) -> dict[int | None, list[dict[str, Any]]]:
    """Queued/running fit jobs by subject id (few at a time, so filtered in Python: JSON payloads)."""
    by_subject: dict[int | None, list[dict[str, Any]]] = {}
    for job in session.scalars(select(Job).where(Job.kind == "fit", Job.state.in_(LIVE))):
        subject_id = (job.payload or {}).get("subject_id")
        by_subject.setdefault(subject_id, []).append(
            {"id": job.id, "kind": job.kind, "state": job.state.value, "progress": job.progress}
        )
    return by_subject


def subject_listing(session: Session, q: str, limit: int) -> dict[str, Any]:
    """Subjects whose code contains `q` (case-blind), ordered by code, with trial states and fits.

    Three queries whatever the number of subjects: the subjects, trial counts grouped by
    (subject, state), fit counts grouped by subject."""
    where = Subject.code.ilike(f"%{_escape_like(q)}%", escape="\\") if q else true()
    total = session.scalar(select(func.count()).select_from(Subject).where(where))
    rows = session.execute(
        select(Subject.id, Subject.code, Subject.height_m, Subject.mass_kg)
        .where(where)
        .order_by(Subject.code)
        .limit(limit)
    ).all()
    ids = [row.id for row in rows]
    states: dict[int, dict[str, int]] = {}
    fits: dict[int, int] = {}
    if ids:
        for subject_id, state, count in session.execute(
            select(Trial.subject_id, Trial.state, func.count())
            .where(Trial.subject_id.in_(ids))
            .group_by(Trial.subject_id, Trial.state)
        ):
            states.setdefault(subject_id, {})[state.value] = count
        fits = dict(
            session.execute(
                select(Fit.subject_id, func.count()).where(Fit.subject_id.in_(ids)).group_by(Fit.subject_id)
            ).all()
        )
    jobs = _live_fit_jobs(session)
    order = [s.value for s in TrialState]
    subjects = [
        {
            "code": row.code,
            "height_m": row.height_m,
            "mass_kg": row.mass_kg,
            "trial_states": sorted(states.get(row.id, {}).items(), key=lambda kv: order.index(kv[0])),
            "fits": fits.get(row.id, 0),
            "jobs": jobs.get(row.id, []),
        }
        for row in rows
    ]
    return {"subjects": subjects, "total": total}


def _escape_like(text: str) -> str:
    return text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")


def normal_set(key: str, data_dir: Path) -> NormativeSet | None:
    """The normal set `key` (shipped, ../shared or a lab's), None for "none" or an unknown key."""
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
def _installed_sets() -> tuple[str, ...]:
    return tuple(installed_sets())


def normal_set_keys(data_dir: Path) -> list[str]:
    return [*_installed_sets(), *normal_sets.lab_set_keys(data_dir)]


def available_normal_sets(data_dir: Path) -> list[NormativeSet]:
    return [n for n in (normal_set(key, data_dir) for key in normal_set_keys(data_dir)) if n]


def int_or_none(value: str | UploadFile | None) -> int | None:
    """A form or query value as an int; None when absent, empty or not a number."""
    try:
        return int(value) if isinstance(value, str) and value != "" else None
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class ReportChoice:
    """What the report shows: ?visit= (default: the latest visit with processed walks),
    ?compare= (a second visit to overlay), ?trial= and ?fit= (the model-fit detail), ?normal=."""

    visit_id: int | None = None
    compare_id: int | None = None
    trial_id: int | None = None
    fit_id: int | None = None
    normal_key: str = DEFAULT_NORMAL

    @classmethod
    def from_query(cls, query: Mapping[str, str]) -> ReportChoice:
        return cls(
            int_or_none(query.get("visit")),
            int_or_none(query.get("compare")),
            int_or_none(query.get("trial")),
            int_or_none(query.get("fit")),
            str(query.get("normal") or DEFAULT_NORMAL)[:80],
        )


def _group(charts: list[dict[str, Any]]) -> list[dict[str, Any]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for chart in charts:
        groups.setdefault(chart["group"], []).append(chart)
    return [{"name": name, "charts": items} for name, items in groups.items()]


def _processed_walks(trials: list[Trial]) -> list[Trial]:
    return [t for t in trials if t.kind == "walk" and t.state == TrialState.processed and t.result]


def _visit_rows(session: Session, subject: Subject, trials: list[Trial]) -> list[dict[str, Any]]:
    walks = _processed_walks(trials)
    rows = []
    for visit in list_visits(session, subject):
        mine = [t for t in trials if t.visit_id == visit.id]
        rows.append(
            {
                "visit": visit,
                "id": visit.id,
                "name": visit_name(visit),
                "trials": mine,
                "walks": [t for t in walks if t.visit_id == visit.id],
            }
        )
    orphans = [t for t in trials if t.visit_id is None]
    if orphans:
        rows.append(
            {
                "visit": None,
                "id": None,
                "name": "trials without a visit",
                "trials": orphans,
                "walks": [t for t in walks if t.visit_id is None],
            }
        )
    return rows


def _chosen_visit(rows: list[dict[str, Any]], visit_id: int | None) -> dict[str, Any] | None:
    if visit_id is not None:
        found = next((r for r in rows if r["id"] == visit_id), None)
        if found is not None:
            return found
    with_walks = [r for r in rows if r["walks"] and r["id"] is not None] or [r for r in rows if r["walks"]]
    candidates = with_walks or rows
    return candidates[-1] if candidates else None


def subject_report_stamp(session: Session, code: str, data_dir: Path) -> tuple[object, ...]:
    """What the subject report page is made of besides the query and the viewer: the report's
    version (subject, trials and their processing, visits, fits), the live fit jobs (their
    progress), the lab's normal sets. Equal stamps, equal pages. NotFound when there is no such
    subject. Read it in the snapshot the page is made in."""
    jobs = sorted((sid or 0, tuple(j.values())) for sid, js in _live_fit_jobs(session).items() for j in js)
    return subject_report_version(session, code), tuple(jobs), normal_sets.lab_sets_stamp(data_dir)


def subject_report_context(
    session: Session, code: str, choice: ReportChoice, data_dir: Path
) -> dict[str, Any] | None:
    """Everything the subject report template shows, or None when there is no such subject."""
    subject = session.scalar(select(Subject).where(Subject.code == code))
    if subject is None:
        return None
    trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)))
    rows = _visit_rows(session, subject, trials)
    visit = _chosen_visit(rows, choice.visit_id)
    compare = (
        next((r for r in rows if r["id"] == choice.compare_id and r is not visit), None)
        if choice.compare_id is not None
        else None
    )
    normal = normal_set(choice.normal_key, data_dir)
    walks = visit["walks"] if visit else []
    summary = clinical_view.visit_summary([t.result for t in walks], normal) if walks else None
    if summary is not None:
        summary["chart_groups"] = _group(summary["charts"])
    context = {
        "subject": subject,
        "trials": trials,
        "visits": rows,
        "visit": visit,
        "compare": compare,
        "normal": normal,
        "choice": choice,
        "clinical": summary,
        "normal_key": choice.normal_key if normal or choice.normal_key == "none" else DEFAULT_NORMAL,
        "normal_keys": normal_set_keys(data_dir),
        "jobs": list(_live_fit_jobs(session).get(subject.id, []))
        + [
            {"id": t.job_id, "kind": "process", "state": t.state.value, "progress": None}
            for t in trials
            if t.job_id and t.state in (TrialState.queued, TrialState.running)
        ],
    }
    if visit is not None and compare is not None and summary is not None:
        context["comparison"] = _comparison(visit, compare, normal)
    context.update(_detail_context(session, subject, walks, choice, normal))
    return context


def _comparison(
    visit: dict[str, Any], compare: dict[str, Any], normal: NormativeSet | None
) -> dict[str, Any] | None:
    """The two visits, older first: differences are the newer minus the older."""
    older, newer = sorted(
        (visit, compare), key=lambda r: (r["visit"].visit_date, r["id"]) if r["visit"] else (date.min, 0)
    )
    first = clinical_view.pooled([t.result for t in older["walks"]])
    second = clinical_view.pooled([t.result for t in newer["walks"]])
    if first is None or second is None:
        return {
            "error": "one of the two visits has no processed walking trial with clinical curves",
            "names": (older["name"], newer["name"]),
        }
    names = (older["name"], newer["name"])
    result = clinical_view.comparison(first, second, normal, names)
    return {**result, "names": names, "chart_groups": _group(result["charts"])}


def _detail_context(
    session: Session, subject: Subject, walks: list[Trial], choice: ReportChoice, normal: NormativeSet | None
) -> dict[str, Any]:
    """The thesis's half-cycle curves of one trial of the visit and the model fit (the detail)."""
    latest_fit = session.scalar(
        select(Fit).where(Fit.subject_id == subject.id).order_by(Fit.id.desc()).limit(1)
    )
    fitted_sha = (latest_fit.document or {}).get("trial_sha256") if latest_fit else None
    chosen = next((t for t in walks if t.id == choice.trial_id), None) or _default_trial(walks, fitted_sha)
    documents = [_document(t) for t in walks]
    context: dict[str, Any] = {
        "trial": chosen,
        "band_count": sum(1 for d in documents if d.get("normalised")),
        "ts": trial_view.temporal_spatial(_document(chosen)) if chosen else None,
        "trial_charts": _group(trial_view.trial_charts(_document(chosen), documents, normal))
        if chosen
        else [],
    }
    context.update(_fit_context(session, subject.id, choice.fit_id))
    return context


def _default_trial(walks: list[Trial], fitted_sha: str | None) -> Trial | None:
    """The trial of the latest fit, else the latest trial with a half cycle, else the latest."""
    fitted = [
        t
        for t in walks
        if fitted_sha and fitted_sha in (t.sha256, (_document(t).get("source") or {}).get("sha256"))
    ]
    if fitted:
        return fitted[-1]
    with_cycle = [t for t in walks if _document(t).get("normalised")]
    candidates = with_cycle or walks
    return candidates[-1] if candidates else None


def _document(walk: Trial) -> dict[str, Any]:
    """A processed walk's gaitlab.trial.v1 (`_processed_walks` keeps only trials that have one)."""
    if walk.result is None:
        raise ValueError(f"trial {walk.id} has no result document")
    return walk.result


def _fit_context(session: Session, subject_id: int, fit_id: int | None) -> dict[str, Any]:
    fits = list(session.scalars(select(Fit).where(Fit.subject_id == subject_id).order_by(Fit.id)))
    row = next((f for f in fits if f.id == fit_id), None) or (fits[-1] if fits else None)
    if row is None:
        return {"fit": None, "fits": [], "fit_row": None}
    fit = row.document
    events, disc_rows = fit_view.discontinuity_table(fit)
    return {
        "fit": fit,
        "fits": fits,
        "fit_row": row,
        "phases": fit.get("phases") or [],
        "fit_charts": _group(fit_view.fit_charts(fit)),
        "rms_rows": fit_view.rms_table(fit),
        "events": events,
        "disc_rows": disc_rows,
        "fractions": fit_view.sd_fractions(fit),
        "strip": stick_strip(
            "Model (solid) against the experimental joint centres (dotted), equal time steps",
            fit_view.stick_frames(fit),
            chart_id="stick-strip",
        ),
    }


def records_context(session: Session, code: str) -> dict[str, Any] | None:
    """The subject, its visits with their trials, and the other subjects' codes (to move a trial)."""
    subject = session.scalar(select(Subject).where(Subject.code == code))
    if subject is None:
        return None
    trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)))
    return {
        "subject": subject,
        "trials": trials,
        "visits": _visit_rows(session, subject, trials),
        "visit_choices": [(v.id, visit_name(v)) for v in list_visits(session, subject)],
    }


def subject_code(session: Session, subject_id: int) -> str:
    return session.get_one(Subject, subject_id).code


def cohort_context(session: Session) -> dict[str, Any]:
    """Each subject's latest fit → the cohort tables and scatter plots."""
    latest = select(Fit.subject_id, func.max(Fit.id).label("fit_id")).group_by(Fit.subject_id).subquery()
    rows = session.execute(
        select(Subject.code, Subject.height_m, Subject.mass_kg, Fit.document)
        .join(latest, latest.c.subject_id == Subject.id)
        .join(Fit, Fit.id == latest.c.fit_id)
        .order_by(Subject.code)
    ).all()
    table = cohort_view.cohort_rows([(r.code, r.height_m, r.mass_kg, r.document) for r in rows])
    return {
        "rows": table,
        "means": cohort_view.means(table),
        "groups": cohort.GROUPS,
        "table_6_2": cohort_view.table_6_2(table),
        "correlations": cohort_view.correlations(table),
        "source_note": "Statistics computed by the page with scipy.stats from the stored fit documents.",
    }


def job_view(session: Session, job_id: int) -> dict[str, Any] | None:
    job = session.get(Job, job_id)
    if job is None:
        return None
    view = {
        "id": job.id,
        "kind": job.kind,
        "state": job.state.value,
        "attempts": job.attempts,
        "progress": job.progress,
        "error": job.error,
        "subject_code": None,
        "fit_id": (job.result or {}).get("fit_id") if isinstance(job.result, dict) else None,
    }
    subject_id = (job.payload or {}).get("subject_id")
    if subject_id is None and (job.payload or {}).get("trial_id") is not None:
        trial = session.get(Trial, job.payload["trial_id"])
        subject_id = trial.subject_id if trial else None
    if subject_id is not None:
        subject = session.get(Subject, subject_id)
        view["subject_code"] = subject.code if subject else None
    return view


def store_upload(
    app: FastAPI,
    code: str,
    upload: str | UploadFile | None,
    kind: str,
    visit_id: int | None,
    owner_token_id: int | None = None,
) -> tuple[int, int]:
    """Store an uploaded trial through the service's own functions (the API's code path: format
    checked from the content, size limit, content-addressed store, trial row + processing job)
    and place it in its visit (`gaitlab.app.services.visits`); (trial id, visit id)."""
    if kind not in ("walk", "static"):
        raise BadRequest("kind must be walk or static")
    if not isinstance(upload, UploadFile):
        raise BadRequest("choose a C3D or Vicon CSV file to upload")
    settings, db = app.state.settings, app.state.db
    storage = storage_for(settings)
    with db.read() as session:
        subject = get_subject(session, code)
    check_visit(db, subject, visit_id)
    name = check_file_name(upload.filename)
    stored, fmt = store_file(storage, upload.file, settings)
    with db.write() as session:
        trial_id = add_trial(
            session, subject, stored, fmt, kind, name, settings.max_attempts, owner_token_id=owner_token_id
        ).trial.id
    return trial_id, place_upload(db, storage, code, trial_id, visit_id)


def request_fit(
    app: FastAPI, code: str, model: str, trial_id: int | None, owner_token_id: int | None = None
) -> int:
    """Queue a fit through the service's own function (idempotent: the same inputs, the same job;
    owned by the signed-in token, whose quota it counts against)."""
    if model not in ("sum", "continuous"):
        raise BadRequest("model must be sum or continuous")
    settings = app.state.settings
    with app.state.db.write() as session:
        subject = get_subject(session, code)
        job, _ = service_request_fit(
            session,
            subject,
            model=model,
            trial_id=trial_id,
            seed=0,
            max_attempts=settings.max_attempts,
            owner_token_id=owner_token_id,
        )
        return job.id
