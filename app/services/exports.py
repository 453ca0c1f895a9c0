"""Exports of stored trials and visits: files to download (CSV, C3D, OpenSim, PNG/SVG, PDF).

    trial_export(session, storage, trial_id, fmt, normal_key) -> ExportFile
    visit_export(session, subject_code, visit_id, fmt, normal_key) -> ExportFile
    visit_clinical(session, subject_code, visit_id, normal_key) -> dict     the pooled curves as JSON

csv, table-csv, pdf, png and svg come from the stored, processed documents (a visit's walking
trials pooled: every cycle of every trial); c3d, trc and mot are of one stored trial file,
processed again as its job processed it (the subject's height, mass and marker map, the static
trial the job used). The PDF names the subject by its lab code (gaitlab stores no names) and
carries the subject's latest model fit as its appendix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from gaitlab.app.core.errors import Conflict, NotFound
from gaitlab.app.core.storage import Storage
from gaitlab.app.core.version import code_version
from gaitlab.app.db.models import Fit, Subject, Trial, TrialState, Visit
from gaitlab.app.services.subjects import get_subject
from gaitlab.app.services.trials import get_trial
from gaitlab.pipeline.clinical.curves import pool_clinical
from gaitlab.pipeline.clinical.out_of_band import joint_summaries, out_of_band
from gaitlab.pipeline.exports.pdf_summary import ReportHeader
from gaitlab.pipeline.exports.trial_exports import (
    EXPORT_FORMATS,
    MEDIA_TYPES,
    SUFFIXES,
    ProcessOptions,
    documents_export,
    documents_figure,
    export_bytes,
)
from gaitlab.pipeline.normative.sets import load_normative_set

DOWNLOADS = EXPORT_FORMATS + ("png", "svg")
FROM_DOCUMENTS = ("csv", "table-csv", "pdf", "png", "svg")


@dataclass(frozen=True)
class ExportFile:
    data: bytes
    media_type: str
    filename: str
    warnings: list[str] = field(default_factory=list)


def _processed(trial: Trial) -> dict[str, Any]:
    if trial.state != TrialState.processed or not trial.result:
        raise Conflict(
            f"trial {trial.id} is not processed yet (state {trial.state.value}): export it "
            "when its processing job has finished"
        )
    return trial.result


def _latest_fit(session: Session, subject: Subject) -> dict[str, Any] | None:
    fit = session.scalars(select(Fit).where(Fit.subject_id == subject.id).order_by(Fit.id.desc())).first()
    return None if fit is None else fit.document


def _header(subject: Subject, visit: Visit | None, trials: list[Trial]) -> ReportHeader:
    generated = f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, gaitlab {code_version()}"
    return ReportHeader(
        patient=subject.code,
        visit=visit.label if visit else "",
        visit_date=visit.visit_date.isoformat() if visit else "",
        visit_notes=visit.notes if visit else "",
        trials=tuple(t.file_name for t in trials),
        height_m=subject.height_m,
        mass_kg=subject.mass_kg,
        generated=generated,
    )


def _from_documents(
    session: Session,
    subject: Subject,
    visit: Visit | None,
    trials: list[Trial],
    fmt: str,
    normal_key: str | None,
    stem: str,
) -> ExportFile:
    normal = load_normative_set(normal_key) if normal_key else None
    documents = [_processed(t) for t in trials]
    if fmt in ("png", "svg"):  # "pdf" is the clinical summary, not the figure alone
        data = documents_figure(documents, fmt, normal, title=f"{subject.code} {stem}")
    else:
        data = documents_export(
            documents,
            fmt,
            normal,
            _header(subject, visit, trials),
            _latest_fit(session, subject) if fmt == "pdf" else None,
        )
    return ExportFile(data, MEDIA_TYPES[fmt], f"{subject.code}-{stem}{SUFFIXES[fmt]}")


def trial_export(
    session: Session, storage: Storage, trial_id: int, fmt: str, normal_key: str | None = None
) -> ExportFile:
    """One stored trial as `fmt` (module docstring)."""
    trial = get_trial(session, trial_id)
    subject = session.get_one(Subject, trial.subject_id)
    visit = session.get(Visit, trial.visit_id) if trial.visit_id else None
    if fmt in FROM_DOCUMENTS:
        return _from_documents(session, subject, visit, [trial], fmt, normal_key, f"trial{trial.id}")
    result = _processed(trial)
    provenance = trial.provenance or {}
    static_sha = (provenance.get("inputs") or {}).get("static")
    parameters = provenance.get("parameters") or {}
    height_m, mass_kg = (
        parameters.get("height_m", subject.height_m),
        parameters.get("mass_kg", subject.mass_kg),
    )
    options = ProcessOptions(
        static_path=str(storage.path_for(static_sha)) if static_sha else None,
        marker_map=parameters.get("marker_map") or (subject.document or {}).get("markers"),
        height_mm=1000.0 * height_m if height_m else None,
        mass_kg=mass_kg,
    )
    source = storage.path_for(trial.sha256)
    if not source.exists():
        raise NotFound(f"the file of trial {trial.id} is no longer in the store")
    if result.get("source", {}).get("format") == "vicon-csv" and fmt == "c3d":
        raise Conflict(f"trial {trial.id} is a Nexus CSV: only a C3D trial can be exported as C3D")
    data, warnings = export_bytes([str(source)], fmt, options)
    return ExportFile(data, MEDIA_TYPES[fmt], f"{subject.code}-trial{trial.id}{SUFFIXES[fmt]}", warnings)


def _visit_trials(session: Session, subject_code: str, visit_id: int) -> tuple[Subject, Visit, list[Trial]]:
    """The subject, the visit and its processed walking trials (409 when there is none)."""
    subject = get_subject(session, subject_code)
    visit = session.get(Visit, visit_id)
    if visit is None or visit.subject_id != subject.id:
        raise NotFound(f"subject {subject_code} has no visit {visit_id}")
    trials = list(
        session.scalars(
            select(Trial)
            .where(Trial.visit_id == visit.id, Trial.kind == "walk", Trial.state == TrialState.processed)
            .order_by(Trial.id)
        )
    )
    if not trials:
        raise Conflict(f"visit {visit_id} of {subject_code} has no processed walking trial yet")
    return subject, visit, trials


def visit_export(
    session: Session, subject_code: str, visit_id: int, fmt: str, normal_key: str | None = None
) -> ExportFile:
    """A visit's processed walking trials, pooled, as csv, table-csv, pdf, png or svg."""
    if fmt not in FROM_DOCUMENTS:
        raise Conflict(f"a visit exports as {', '.join(FROM_DOCUMENTS)}; export {fmt} per trial")
    subject, visit, trials = _visit_trials(session, subject_code, visit_id)
    return _from_documents(session, subject, visit, trials, fmt, normal_key, f"visit{visit.id}")


def visit_clinical(
    session: Session, subject_code: str, visit_id: int, normal_key: str | None = None
) -> dict[str, Any]:
    """A visit's pooled clinical curves as JSON for the pages: {"clinical": ClinicalDoc,
    "trial_ids", "out_of_band": out_of_band(...) | null, "summaries": {joint: line}}."""
    _, _, trials = _visit_trials(session, subject_code, visit_id)
    clinical = pool_clinical([_processed(t) for t in trials])
    bands = out_of_band(clinical, load_normative_set(normal_key)) if normal_key else None
    return {
        "clinical": clinical.model_dump(mode="json"),
        "trial_ids": [t.id for t in trials],
        "out_of_band": bands,
        "summaries": joint_summaries(bands) if bands else {},
    }
