"""One entry point for every export of one trial (or a visit's trials): the CLI and the API call it.

    EXPORT_FORMATS = csv, table-csv, c3d, trc, mot, pdf
    clinical_from(paths, options) -> (ClinicalDoc, [TrialDocument])
    export_bytes(paths, fmt, options, normal=None, header=None) -> (bytes, warnings)
    figure_bytes(paths, fmt, options, normal=None, title="") -> bytes          png | svg | pdf
    documents_export(documents, fmt, …), documents_figure(documents, fmt, …)   from stored documents

`paths`: walking trials (C3D or Nexus CSV, processed here with `options`) or processed
`gaitlab.trial.v1` documents (`.json`). Several trials are pooled into one set of curves
(`pool_clinical`: a visit). The C3D, .trc and .mot exports are of one trial file (they carry its
frames), and the C3D export needs a C3D.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitlab.pipeline.clinical.curves import pool_clinical
from gaitlab.pipeline.clinical.frames import clinical_frames
from gaitlab.pipeline.clinical.out_of_band import out_of_band
from gaitlab.pipeline.documents.clinical import ClinicalDoc
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.exports.c3d_export import ExportEvent, export_c3d
from gaitlab.pipeline.exports.curves_csv import curves_csv, table_csv
from gaitlab.pipeline.exports.figures import FORMATS as FIGURE_FORMATS
from gaitlab.pipeline.exports.figures import clinical_figure
from gaitlab.pipeline.exports.opensim import mot_text, trc_text
from gaitlab.pipeline.exports.pdf_summary import ReportHeader, clinical_pdf
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.normative.sets import NormativeSet
from gaitlab.pipeline.process import floor_mm, prepare_trial, process_read_trial

EXPORT_FORMATS = ("csv", "table-csv", "c3d", "trc", "mot", "pdf")
MEDIA_TYPES = {
    "csv": "text/csv",
    "table-csv": "text/csv",
    "c3d": "application/octet-stream",
    "trc": "text/plain",
    "mot": "text/plain",
    "pdf": "application/pdf",
    "png": "image/png",
    "svg": "image/svg+xml",
}
SUFFIXES = {
    "csv": ".csv",
    "table-csv": ".csv",
    "c3d": ".c3d",
    "trc": ".trc",
    "mot": ".mot",
    "pdf": ".pdf",
    "png": ".png",
    "svg": ".svg",
}


Paths = Sequence[str | os.PathLike[str]]  # trial files (.c3d / Nexus .csv) or processed .json documents
Documents = Sequence[TrialDocument | dict[str, Any]]  # processed trial documents, models or JSON dicts


@dataclass(frozen=True)
class ProcessOptions:
    """How to process a raw trial (as `gaitlab process`)."""

    static_path: str | None = None
    marker_map: dict[str, str] | None = None
    hip_method: str = "harrington"
    height_mm: float | None = None
    mass_kg: float | None = None


def _is_document(path: str | os.PathLike[str]) -> bool:
    return Path(path).suffix.lower() == ".json"


def load_document(path: str | os.PathLike[str]) -> TrialDocument:
    """A processed trial document from a `.json` file; GaitlabError saying what is wrong."""
    try:
        return TrialDocument.model_validate(json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, ValueError) as error:
        raise GaitlabError(
            f"{path} is not a gaitlab.trial.v1 document ({str(error).splitlines()[0]}); "
            "give the walking trial (.c3d/.csv) or the output of `gaitlab process`"
        ) from None


def _process(
    path: str | os.PathLike[str], options: ProcessOptions
) -> tuple[Trial, Trial | None, TrialDocument]:
    trial = read_trial(path)
    static = read_trial(options.static_path) if options.static_path else None
    document = process_read_trial(
        trial,
        path,
        static_trial=static,
        marker_map=options.marker_map,
        hip_method=options.hip_method,
        subject_height_mm=options.height_mm,
        subject_mass_kg=options.mass_kg,
    )
    return trial, static, document


def clinical_from(paths: Paths, options: ProcessOptions) -> tuple[ClinicalDoc, list[TrialDocument]]:
    """The pooled clinical curves of these trials or documents, and their documents."""
    if not paths:
        raise GaitlabError("give at least one trial")
    documents = [load_document(p) if _is_document(p) else _process(p, options)[2] for p in paths]
    return pool_clinical(documents), documents


def export_bytes(
    paths: Paths,
    fmt: str,
    options: ProcessOptions,
    normal: NormativeSet | None = None,
    header: ReportHeader | None = None,
    fit: dict[str, Any] | None = None,
) -> tuple[bytes, list[str]]:
    """The export `fmt` (EXPORT_FORMATS) of `paths` as bytes, and warnings for the user."""
    if fmt not in EXPORT_FORMATS:
        raise GaitlabError(f"unknown export format {fmt!r}; choose one of {', '.join(EXPORT_FORMATS)}")
    if fmt in ("c3d", "trc", "mot"):
        return _frames_export(paths, fmt, options)
    _, documents = clinical_from(paths, options)
    header = header or ReportHeader(patient="(not given)", trials=tuple(Path(p).name for p in paths))
    return documents_export(documents, fmt, normal, header, fit), []


def documents_export(
    documents: Documents,
    fmt: str,
    normal: NormativeSet | None = None,
    header: ReportHeader | None = None,
    fit: dict[str, Any] | None = None,
) -> bytes:
    """csv, table-csv or pdf of processed trial documents (models or JSON dicts), pooled."""
    if fmt not in ("csv", "table-csv", "pdf"):
        raise GaitlabError(
            f"the {fmt} export needs the trial file, not its processed document; choose csv, table-csv or pdf"
        )
    clinical = pool_clinical(documents)
    if fmt == "csv":
        return curves_csv(clinical, normal).encode("utf-8")
    if fmt == "table-csv":
        return table_csv(clinical).encode("utf-8")
    warnings = [w for d in documents for w in (d.get("warnings", []) if isinstance(d, dict) else d.warnings)]
    return clinical_pdf(header or ReportHeader(patient="(not given)"), clinical, normal, warnings, fit)


def _frames_export(paths: Paths, fmt: str, options: ProcessOptions) -> tuple[bytes, list[str]]:
    if len(paths) != 1 or _is_document(paths[0]):
        raise GaitlabError(
            f"the {fmt} export is of one walking trial file (.c3d or .csv), not of "
            "several trials or a processed document"
        )
    path = paths[0]
    trial, static, document = _process(path, options)
    prepared = prepare_trial(
        trial,
        static_trial=static,
        marker_map=options.marker_map,
        hip_method=options.hip_method,
        subject_height_mm=options.height_mm,
        subject_mass_kg=options.mass_kg,
    )
    name = Path(path).stem + SUFFIXES[fmt]
    if fmt == "trc":
        return trc_text(prepared.markers, trial.marker_rate_hz, prepared.gait.axes, name).encode("utf-8"), []
    if fmt == "mot":
        text, warnings = mot_text(trial, prepared.gait, name)
        return text.encode("utf-8"), warnings
    if trial.source_format != "c3d":
        raise GaitlabError(
            f"{path} is a {trial.source_format} file: the C3D export adds gaitlab's outputs "
            "to the trial's own C3D; export the .c3d"
        )
    frames, kinds = clinical_frames(
        trial, prepared, document.clinical, floor_mm(trial, prepared.gait, prepared.markers)
    )
    with tempfile.TemporaryDirectory(prefix="gaitlab-export-") as folder:
        events = [ExportEvent(e.side, e.kind, e.time_s, e.source) for e in document.events]
        target = export_c3d(path, frames, kinds, Path(folder) / name, events)
        return target.read_bytes(), []


def figure_bytes(
    paths: Paths, fmt: str, options: ProcessOptions, normal: NormativeSet | None = None, title: str = ""
) -> bytes:
    """The curves figure of trial files or documents as PNG, SVG or PDF bytes."""
    return documents_figure(clinical_from(paths, options)[1], fmt, normal, title)


def documents_figure(
    documents: Documents, fmt: str, normal: NormativeSet | None = None, title: str = ""
) -> bytes:
    """The curves figure of processed trial documents (pooled) as PNG, SVG or PDF bytes."""
    if fmt not in FIGURE_FORMATS:
        raise GaitlabError(f"unknown figure format {fmt!r}; choose one of {', '.join(FIGURE_FORMATS)}")
    clinical = pool_clinical(documents)
    bands = out_of_band(clinical, normal) if normal is not None else None
    figure = clinical_figure(clinical, normal, bands, title=title)
    buffer = io.BytesIO()
    figure.savefig(buffer, format=fmt, dpi=150)
    return buffer.getvalue()
