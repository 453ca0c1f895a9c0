"""The data behind the report routes, as plain service functions that the JSON routes and the
clinician pages (`gaitlab.app.web`) both call.

    subject_report(session, subject_code) -> dict   gaitlab.report.subject.v1
    subject_report_json(session, subject_code, cache, unless=()) -> (version, bytes | None)
                                                    the same as JSON bytes, cached by version
    cohort_report(session) -> dict                  gaitlab.report.cohort.v1

A subject's report is, for now, the subject, its trials' states and processing summary, and its
fits' `rms`, `discontinuities` and `summary` (the thesis's Table 6.1 quantities). The cohort
report adds `gaitlab.pipeline.fit.cohort.cohort_report`'s Tables 6.1, 6.2, 6.3 and 6.5.
"""

from __future__ import annotations

import hashlib
import json
import statistics
from collections.abc import Container
from typing import Any

from sqlalchemy import select, text
from sqlalchemy.orm import Session

from gaitlab.app.core.cache import LruCache
from gaitlab.app.core.text import safe_json as json_safe
from gaitlab.app.core.version import code_version
from gaitlab.app.db.models import Fit, Subject, iso_utc
from gaitlab.app.services.fits import fit_metrics, subject_fits
from gaitlab.app.services.subjects import CODE_PATTERN, get_subject, no_subject, subject_trials, subject_view
from gaitlab.app.services.trials import trial_summary, trial_view
from gaitlab.app.services.visits import list_visits, visit_trial_counts, visit_view
from gaitlab.pipeline.documents.fit import FitDocument
from gaitlab.pipeline.errors import GaitlabError

SUMMARY_KEYS = ("segment_angle_deg", "joint_centre_mm", "moment_Nm", "grf_percent_bw")


def _fit_summary(fit: Fit) -> dict[str, Any]:
    metrics = fit.summary if fit.summary is not None else fit_metrics(fit.document)
    return {"fit_id": fit.id, "model": fit.model, "created_at": iso_utc(fit.created_at), **metrics}


def subject_report(session: Session, subject_code: str) -> dict[str, Any]:
    subject = get_subject(session, subject_code)
    trials = []
    for trial in subject_trials(session, subject, with_result=False):
        view = trial_view(session, trial, subject.code, with_result=False)
        view["visit_id"] = trial.visit_id
        view["summary"] = trial.summary if trial.summary is not None else trial_summary(trial.result)
        trials.append(view)
    counts = visit_trial_counts(session, subject)
    report = {
        "schema": "gaitlab.report.subject.v1",
        "subject": subject_view(subject),
        "visits": [visit_view(v, counts.get(v.id, 0)) for v in list_visits(session, subject)],
        "trials": trials,
        "fits": [_fit_summary(f) for f in subject_fits(session, subject, with_document=False)],
    }
    return report


# Everything `subject_report` reads that can change, in one statement (plain SQL: SQLAlchemy's
# statement building costs more than the query itself here). A trial's summary is written together
# with its final state and a fit is never changed, so the rows below decide the report.
_VERSION_SQL = text("""
SELECT 'subject', s.id, s.created_at, CAST(s.document AS TEXT), NULL, NULL, NULL
  FROM subjects s WHERE s.code = :code
UNION ALL
SELECT 'trial', t.id, t.created_at, t.state, t.error, j.state,
       COALESCE(CAST(t.visit_id AS TEXT), '') || ' ' || t.kind || ' ' || COALESCE(j.error, '')
  FROM subjects s JOIN trials t ON t.subject_id = s.id LEFT JOIN jobs j ON j.id = t.job_id
 WHERE s.code = :code
UNION ALL
SELECT 'visit', v.id, v.created_at, CAST(v.visit_date AS TEXT), v.label, v.notes, NULL
  FROM subjects s JOIN visits v ON v.subject_id = s.id WHERE s.code = :code
UNION ALL
SELECT 'fit', f.id, f.created_at, NULL, NULL, NULL, NULL
  FROM subjects s JOIN fits f ON f.subject_id = s.id WHERE s.code = :code
ORDER BY 1, 2""")


def subject_report_version(session: Session, subject_code: str) -> str:
    """A digest of the subject row, each trial's id, time, state, error, visit and kind with its
    processing job's state and error, the visits, the fits' ids and times, and the code version: equal versions mean
    equal reports (read the version and the report in one `Database.snapshot()`). NotFound when
    there is no such subject."""
    rows = (
        session.execute(_VERSION_SQL, {"code": subject_code}).all()
        if CODE_PATTERN.match(subject_code)
        else []
    )
    if not rows:
        raise no_subject(subject_code)
    return hashlib.sha256(repr((code_version(), [tuple(r) for r in rows])).encode()).hexdigest()[:32]


ReportCache = LruCache[tuple[str, bytes]]


def subject_report_json(
    session: Session, subject_code: str, cache: ReportCache, unless: Container[str] = ()
) -> tuple[str, bytes | None]:
    """(version, the JSON report as bytes) of a subject, from `cache` when the version stored
    there is current; the bytes are None when the version is in `unless` (the caller has that
    one). `session` must be a `Database.snapshot()`."""
    version = subject_report_version(session, subject_code)
    if version in unless:
        return version, None
    cached = cache.get(subject_code)
    if cached is not None and cached[0] == version:
        return cached
    report = subject_report(session, subject_code)
    body = json.dumps(report, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()
    cache.put(subject_code, (version, body))
    return version, body


def cohort_report(session: Session) -> dict[str, Any]:
    """Per subject its latest fit's summary, the mean ± SD of each summary quantity across
    subjects, and — from `gaitlab.pipeline.fit.cohort.cohort_report` — Tables 6.1, 6.2, 6.3 and 6.5
    (`tables`; `tables_error` says why when they cannot be made, e.g. no fit yet)."""
    rows, entries = [], []
    for subject in session.scalars(select(Subject).order_by(Subject.id)):
        fits = subject_fits(session, subject, with_document=False)
        latest = _fit_summary(fits[-1]) if fits else {}
        rows.append(
            {
                "subject_id": subject.code,
                "fit_id": latest.get("fit_id"),
                "model": latest.get("model"),
                "summary": latest.get("summary"),
            }
        )
        if fits:
            entries.append(
                {
                    "fit": fits[-1].document,
                    "height_m": subject.height_m,
                    "mass_kg": subject.mass_kg,
                    "subject_id": subject.code,
                }
            )
    cohort = {}
    for key in SUMMARY_KEYS:
        values = [
            r["summary"][key]
            for r in rows
            if isinstance(r["summary"], dict) and isinstance(r["summary"].get(key), (int, float))
        ]
        cohort[key] = {
            "n": len(values),
            "mean": statistics.fmean(values) if values else None,
            "sd": statistics.stdev(values) if len(values) > 1 else None,
        }
    report = {"schema": "gaitlab.report.cohort.v1", "subjects": rows, "cohort": cohort}
    report.update(_pipeline_tables(entries))
    return report


def _pipeline_tables(entries: list[dict[str, Any]]) -> dict[str, Any]:
    # deferred: gaitlab.pipeline.fit imports CasADi and numba (~1 s), which the API process needs only here
    from gaitlab.pipeline.fit.cohort import CohortEntry  # noqa: PLC0415
    from gaitlab.pipeline.fit.cohort import cohort_report as tables  # noqa: PLC0415

    if not entries:
        return {"tables": None, "tables_error": "no subject has a fit yet"}
    try:
        return {
            "tables": json_safe(
                tables(
                    [
                        CohortEntry(FitDocument.model_validate(e["fit"]), e["height_m"], e["mass_kg"])
                        for e in entries
                    ]
                )
            )
        }
    except GaitlabError as error:
        return {"tables": None, "tables_error": str(error)}
