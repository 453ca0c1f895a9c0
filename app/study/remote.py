"""The study through a running service's queue (`gaitlab study MANIFEST --url URL`): each subject
created (or found: same id, height and mass), its static and walking trials uploaded (the service
keeps one copy per file), a fit of each model asked for (the service's idempotency returns the same
job for the same inputs, so a second run redoes nothing), the jobs polled with the same progress
bar, and the fit documents downloaded into the study folder for the same cohort report. The
service's many workers do the work, so a study can use many machines; the subjects then are the
service's cohort (`GET /cohort/report`). `gaitlab study import STUDY --url URL` does this for a
study folder's manifest.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from gaitlab.app.core.errors import raise_for_problem
from gaitlab.app.study.runner import Outcome
from gaitlab.app.study.store import Study, write_atomic
from gaitlab.pipeline.documents.fit import SubjectDocument, subject_document
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.process_subject import fit_trial_paths

POLL_S = 1.0
DONE = ("succeeded", "failed")


def token(given: str | None) -> str:
    value = given or os.environ.get("GAITLAB_TOKEN")
    if not value:
        raise GaitlabError("--url needs an API token: --token TOKEN or GAITLAB_TOKEN (gaitlab token create)")
    return value


def _check(response: httpx.Response, what: str) -> dict[str, Any]:
    raise_for_problem(response, what)
    return response.json()


def _subject(client: httpx.Client, subject: SubjectDocument) -> None:
    body = subject.model_dump(
        mode="json",
        by_alias=True,
        exclude_none=True,
        include={"schema_", "id", "height_m", "mass_kg", "segment_lengths_m", "markers"},
    )
    r = client.post("/subjects", json=body)
    if r.status_code == 409:
        stored = _check(client.get(f"/subjects/{subject.id}"), f"subject {subject.id}")
        if (stored["height_m"], stored["mass_kg"]) != (subject.height_m, subject.mass_kg):
            raise GaitlabError(
                f"subject {subject.id} exists in the service with height {stored['height_m']} m and "
                f"mass {stored['mass_kg']} kg, not the manifest's; correct one of them"
            )
        return
    _check(r, f"creating subject {subject.id}")


def _upload(client: httpx.Client, subject_id: str, path: str, kind: str) -> int:
    with open(path, "rb") as handle:
        r = client.post(
            f"/subjects/{subject_id}/trials",
            params={"kind": kind},
            files={"file": (Path(path).name, handle, "application/octet-stream")},
        )
    return int(_check(r, f"uploading {path}")["trial_id"])


def _submit(
    client: httpx.Client, subject: SubjectDocument, models: tuple[str, ...], seed: int
) -> dict[str, int]:
    """{model: job id} for one subject (created, its files uploaded)."""
    _subject(client, subject)
    if subject.static:
        _upload(client, subject.id, subject.static, "static")
    walks = [_upload(client, subject.id, p, "walk") for p in fit_trial_paths(subject)]
    return {
        m: int(
            _check(
                client.post(
                    f"/subjects/{subject.id}/fits", json={"model": m, "trial_id": walks[0], "seed": seed}
                ),
                f"asking for the {m} fit of {subject.id}",
            )["job_id"]
        )
        for m in models
    }


def run_remote(
    study: Study,
    subjects: list[SubjectDocument],
    models: tuple[str, ...],
    url: str,
    secret: str,
    seed: int,
    client: httpx.Client | None = None,
    on_outcome: Callable[[Outcome], None] | None = None,
) -> list[Outcome]:
    """Fit every subject through the service at `url`; fit documents into `study`. Returns outcomes."""
    own = client is None
    client = client or httpx.Client(base_url=url, timeout=120.0)
    client.headers["Authorization"] = f"Bearer {secret}"
    try:
        jobs: dict[tuple[str, str], int] = {}
        outcomes = {s.id: Outcome(s.id) for s in subjects}
        for s in subjects:
            try:
                jobs.update({(s.id, m): j for m, j in _submit(client, s, models, seed).items()})
            except GaitlabError as error:
                outcomes[s.id].failed.update({m: str(error) for m in models})
                if on_outcome:
                    on_outcome(outcomes[s.id])
        _wait(client, study, jobs, outcomes, on_outcome)
        return list(outcomes.values())
    finally:
        if own:
            client.close()


def _wait(
    client: httpx.Client,
    study: Study,
    jobs: dict[tuple[str, str], int],
    outcomes: dict[str, Outcome],
    on_outcome: Callable[[Outcome], None] | None,
) -> None:
    pending = dict(jobs)
    while pending:
        for (subject_id, model), job_id in list(pending.items()):
            job = _check(client.get(f"/jobs/{job_id}"), f"job {job_id}")
            if job["state"] not in DONE:
                continue
            del pending[(subject_id, model)]
            one = Outcome(subject_id)
            if job["state"] == "failed":
                one.failed[model] = job.get("error") or "the fit job failed"
            else:
                fit = _check(client.get(f"/fits/{job['fit_id']}"), f"fit {job['fit_id']}")
                write_atomic(remote_fit_path(study, subject_id, model), json.dumps(fit))
                one.fitted.append(model)
            outcomes[subject_id].failed.update(one.failed)
            outcomes[subject_id].fitted += one.fitted
            if on_outcome:
                on_outcome(one)
        if pending:
            time.sleep(POLL_S)


def remote_fit_path(study: Study, subject_id: str, model: str) -> Path:
    return study.root / "fits" / f"{subject_id}.{model}.service.json"


def study_subjects(folder: Path) -> list[SubjectDocument]:
    """The subjects of a study folder (its manifest.json, written by `gaitlab study`)."""
    path = folder / "manifest.json"
    if not path.is_file():
        raise GaitlabError(f"{folder} is not a study folder (no manifest.json); run gaitlab study first")
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return [subject_document(s) for s in data.get("subjects", [])]
