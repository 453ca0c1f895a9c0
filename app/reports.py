"""The data behind the report routes, as plain service functions that the JSON routes and the
clinician pages (`app.web`) both call.

    subject_report(session, subject_code) -> dict   gaitlab.report.subject.v1
    cohort_report(session) -> dict                  gaitlab.report.cohort.v1

A subject's report is, for now, the subject, its trials' states and processing summary, and its
fits' `rms`, `discontinuities` and `summary` (the thesis's Table 6.1 quantities). When the fit
engineer's `pipeline.fit.report` / `pipeline.fit.cohort` exist and accept these documents, the
`pipeline_report` field carries their output.
"""
from __future__ import annotations

from app.db.models import iso_utc

import logging
import statistics

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import Fit, Subject
from app.fits import subject_fits
from app.subjects import get_subject, subject_trials, subject_view
from app.trials import trial_view

log = logging.getLogger("gaitlab.reports")
SUMMARY_KEYS = ("segment_angle_deg", "joint_centre_mm", "moment_Nm", "grf_percent_bw")


def _trial_summary(result: dict | None) -> dict | None:
    if not result:
        return None
    return {"cycle": result.get("cycle"), "cycle_error": result.get("cycle_error"),
            "pelvis": result.get("pelvis"), "lab_axes": result.get("lab_axes"),
            "events": result.get("events"), "warnings": result.get("warnings", [])}


def _fit_summary(fit: Fit) -> dict:
    doc = fit.document or {}
    return {"fit_id": fit.id, "model": fit.model, "created_at": iso_utc(fit.created_at),
            "code_version": doc.get("code_version"), "rms": doc.get("rms"),
            "discontinuities": doc.get("discontinuities"), "summary": doc.get("summary"),
            "cost": doc.get("cost")}


def subject_report(session: Session, subject_code: str) -> dict:
    subject = get_subject(session, subject_code)
    trials = []
    for trial in subject_trials(session, subject):
        view = trial_view(session, trial, subject.code, with_result=False)
        view["summary"] = _trial_summary(trial.result)
        trials.append(view)
    report = {"schema": "gaitlab.report.subject.v1", "subject": subject_view(subject),
              "trials": trials, "fits": [_fit_summary(f) for f in subject_fits(session, subject)]}
    extra = _pipeline_subject_report(report)
    if extra is not None:
        report["pipeline_report"] = extra
    return report


def _pipeline_subject_report(report: dict) -> dict | None:
    try:
        from pipeline.fit import report as fit_report
    except ImportError:
        return None
    build = getattr(fit_report, "subject_report", None)
    if build is None:
        return None
    try:
        return build(report)
    except Exception as error:      # the pipeline's report is a bonus; never break the route
        log.warning("pipeline.fit.report.subject_report failed: %s", error)
        return None


def cohort_report(session: Session) -> dict:
    """Per subject its latest fit's summary, and the mean ± SD of each summary quantity across
    subjects (Tables 6.1/6.3/6.5 layout: one row per subject, then the cohort line)."""
    rows = []
    for subject in session.scalars(select(Subject).order_by(Subject.id)):
        fits = subject_fits(session, subject)
        latest = fits[-1] if fits else None
        rows.append({"subject_id": subject.code, "fit_id": latest.id if latest else None,
                     "model": latest.model if latest else None,
                     "summary": (latest.document or {}).get("summary") if latest else None})
    cohort = {}
    for key in SUMMARY_KEYS:
        values = [r["summary"][key] for r in rows
                  if isinstance(r["summary"], dict) and isinstance(r["summary"].get(key), (int, float))]
        cohort[key] = {"n": len(values), "mean": statistics.fmean(values) if values else None,
                       "sd": statistics.stdev(values) if len(values) > 1 else None}
    return {"schema": "gaitlab.report.cohort.v1", "subjects": rows, "cohort": cohort}
