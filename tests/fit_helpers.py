"""`fit_files(subject)`: what `gaitlab fit SUBJECT.json` does (process the subject's files, fit),
returning the gaitlab.fit.v1 JSON the CLI writes; for tests that read a fit as its users do."""

from __future__ import annotations

from gaitlab.pipeline.documents.fit import subject_document
from gaitlab.pipeline.fit.subject_fit import fit_subject
from gaitlab.pipeline.process_subject import process_subject


def fit_files(subject: dict, **options) -> dict:
    subj = subject_document(subject)
    return fit_subject(subj, process_subject(subj), **options).model_dump(by_alias=True, mode="json")
