"""A subject's trial files processed as the subject's (`gaitlab fit`, `gaitlab study`): with the
subject document's height, mass, static trial and marker map, so the GRF % BW targets, HAT CM and
experimental moments use the mass the model has (docs/processing.md "Subject height and mass")."""

from __future__ import annotations

from gaitlab.pipeline.documents.fit import Subject, SubjectDocument
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.process import process_trial


def process_for_subject(subject: Subject, path: str, static_path: str | None = None) -> TrialDocument:
    """One trial file processed with the subject's height, mass and marker map."""
    return process_trial(
        path,
        static_path=static_path,
        marker_map=subject.markers,
        subject_height_mm=1000.0 * subject.height_m,
        subject_mass_kg=subject.mass_kg,
    )


def fit_trial_paths(subject: SubjectDocument) -> list[str]:
    """The subject's walking trials, the one to fit (`fit_trial`, else the first) first."""
    chosen = subject.fit_trial or (subject.trials[0] if subject.trials else None)
    if not chosen:
        raise GaitlabError(f"subject {subject.id!r} has no walking trial; add one to `trials`")
    return [chosen] + [p for p in subject.trials if p != chosen]


def process_subject(subject: SubjectDocument) -> list[TrialDocument]:
    """Every walking trial of the subject processed, the one to fit first (`fit_subject`'s input)."""
    return [process_for_subject(subject, p, subject.static) for p in fit_trial_paths(subject)]
