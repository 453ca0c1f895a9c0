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

import logging
import statistics

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import Fit, Subject, iso_utc
from app.jobs import json_safe
from app.fits import fit_metrics, subject_fits
from app.subjects import get_subject, subject_trials, subject_view
from app.trials import trial_summary, trial_view
from pipeline.errors import GaitlabError

log = logging.getLogger("gaitlab.reports")
SUMMARY_KEYS = ("segment_angle_deg", "joint_centre_mm", "moment_Nm", "grf_percent_bw")


def _fit_summary(fit: Fit) -> dict:
    metrics = fit.summary if fit.summary is not None else fit_metrics(fit.document)
    return {"fit_id": fit.id, "model": fit.model, "created_at": iso_utc(fit.created_at), **metrics}


def subject_report(session: Session, subject_code: str) -> dict:
    subject = get_subject(session, subject_code)
    trials = []
    for trial in subject_trials(session, subject, with_result=False):
        view = trial_view(session, trial, subject.code, with_result=False)
        view["summary"] = trial.summary if trial.summary is not None else trial_summary(trial.result)
        trials.append(view)
    report = {"schema": "gaitlab.report.subject.v1", "subject": subject_view(subject),
              "trials": trials, "fits": [_fit_summary(f) for f in subject_fits(session, subject, with_document=False)]}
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
    """Per subject its latest fit's summary, the mean ± SD of each summary quantity across
    subjects, and — from `pipeline.fit.cohort.cohort_report` — Tables 6.1, 6.2, 6.3 and 6.5
    (`tables`; `tables_error` says why when they cannot be made, e.g. no fit yet)."""
    rows, entries = [], []
    for subject in session.scalars(select(Subject).order_by(Subject.id)):
        fits = subject_fits(session, subject, with_document=False)
        latest = _fit_summary(fits[-1]) if fits else {}
        rows.append({"subject_id": subject.code, "fit_id": latest.get("fit_id"),
                     "model": latest.get("model"), "summary": latest.get("summary")})
        if fits:
            entries.append({"fit": fits[-1].document, "height_m": subject.height_m,
                            "mass_kg": subject.mass_kg, "subject_id": subject.code})
    cohort = {}
    for key in SUMMARY_KEYS:
        values = [r["summary"][key] for r in rows
                  if isinstance(r["summary"], dict) and isinstance(r["summary"].get(key), (int, float))]
        cohort[key] = {"n": len(values), "mean": statistics.fmean(values) if values else None,
                       "sd": statistics.stdev(values) if len(values) > 1 else None}
    report = {"schema": "gaitlab.report.cohort.v1", "subjects": rows, "cohort": cohort}
    report.update(_pipeline_tables(entries))
    return report


def _pipeline_tables(entries: list[dict]) -> dict:
    try:
        from pipeline.fit.cohort import cohort_report as tables
    except ImportError:
        return {"tables": None, "tables_error": "cohort tables are not available in this build"}
    if not entries:
        return {"tables": None, "tables_error": "no subject has a fit yet"}
    try:
        return {"tables": json_safe(tables(entries))}
    except GaitlabError as error:
        return {"tables": None, "tables_error": str(error)}
    except Exception as error:       # a bug in the tables must not take the report down
        log.exception("pipeline.fit.cohort.cohort_report failed")
        return {"tables": None, "tables_error": f"internal error ({type(error).__name__})"}
