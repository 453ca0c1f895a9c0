"""The study folder: one JSON document per trial and per fit, named by the hash of its inputs and
the code version (so a second run finds what is done and redoes nothing; new code or new inputs get
new documents), written atomically (a temporary file in the same folder, then `os.replace`), so an
interrupted run never leaves a half-written document.

    STUDY/manifest.json                              the subjects as read
    STUDY/trials/<subject>/<file>.<key>.json         gaitlab.trial.v1
    STUDY/fits/<subject>.<model>.<key>.json          gaitlab.fit.v1
    STUDY/failures/<subject>.<model>.json            why that subject's fit failed (this run)
    STUDY/report/<model>/...                         the cohort report (gaitlab.app.study.report)
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitlab.pipeline.documents.fit import SubjectDocument

KEY_CHARS = 16
TEMP_PREFIX = ".tmp-"


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def key_of(parts: dict[str, Any]) -> str:
    blob = json.dumps(parts, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:KEY_CHARS]


def write_atomic(path: Path, text: str) -> None:
    """`text` at `path`, all or nothing: a temp file beside it, flushed, then renamed over it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f"{TEMP_PREFIX}{os.getpid()}-{path.name}")
    try:
        with open(temp, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)


@dataclass(frozen=True)
class SubjectPlan:
    """Where one subject's documents go: a trial document per walking trial (the fitted one first)
    and a fit document per model, each path carrying the hash of its inputs."""

    subject: SubjectDocument
    trial_paths: tuple[str, ...]
    trial_docs: tuple[Path, ...]
    fit_docs: dict[str, Path]
    failure_docs: dict[str, Path]
    fit_settings: dict[str, Any] = field(default_factory=dict)  # fit_subject(settings=…); {}: defaults


class Study:
    def __init__(self, root: str | Path, code_version: str):
        self.root, self.code_version = Path(root), code_version

    def plan(
        self,
        subject: SubjectDocument,
        trial_paths: list[str],
        models: tuple[str, ...],
        seed: int = 0,
        fit_settings: dict[str, Any] | None = None,
    ) -> SubjectPlan:
        static = file_sha256(subject.static) if subject.static else None
        person = subject.model_dump(mode="json", include={"height_m", "mass_kg", "markers"})
        trial_keys = [
            key_of(
                {
                    "kind": "trial",
                    "file": file_sha256(p),
                    "static": static,
                    **person,
                    "code": self.code_version,
                }
            )
            for p in trial_paths
        ]
        trial_docs = tuple(
            self.root / "trials" / subject.id / f"{Path(p).name}.{k}.json"
            for p, k in zip(trial_paths, trial_keys, strict=True)
        )
        fit_parts = {
            "trials": trial_keys,
            "lengths": subject.lengths_m(),
            **person,
            "seed": seed,
            "code": self.code_version,
            **({"settings": fit_settings} if fit_settings else {}),  # (keys of earlier studies kept)
        }
        fit_docs = {
            m: self.root
            / "fits"
            / f"{subject.id}.{m}.{key_of({'kind': 'fit', 'model': m, **fit_parts})}.json"
            for m in models
        }
        failures = {m: self.root / "failures" / f"{subject.id}.{m}.json" for m in models}
        return SubjectPlan(
            subject, tuple(trial_paths), trial_docs, fit_docs, failures, dict(fit_settings or {})
        )

    def write_manifest(self, subjects: list[SubjectDocument]) -> None:
        write_atomic(
            self.root / "manifest.json",
            json.dumps(
                {
                    "schema": "gaitlab.study.v1",
                    "subjects": [
                        s.model_dump(mode="json", by_alias=True, exclude_none=True) for s in subjects
                    ],
                },
                indent=1,
            ),
        )

    def remove_stale_temps(self) -> int:
        """Temp files of a run that was killed outright (SIGKILL: no `finally`); never documents."""
        stale = list(self.root.rglob(f"{TEMP_PREFIX}*")) if self.root.exists() else []
        for path in stale:
            path.unlink(missing_ok=True)
        return len(stale)
