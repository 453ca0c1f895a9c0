"""A lab's own normal sets: built from its healthy subjects' processed trials, kept as
`gaitlab.normal-set.v1` JSON files in `<data dir>/normal-sets/<key>.json` (written atomically).

    lab_set_keys(data_dir)             the stored sets' keys, as offered on the pages ("lab:<key>")
    lab_sets_stamp(data_dir)           (file name, mtime, size) of each stored set: changes with them
    load_lab_set(data_dir, key)        a stored set
    build_lab_set(session, codes, …)   a set from the listed subjects' processed walking trials
    save_lab_set(data_dir, normal)     store it (replacing a set with the same key)
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from gaitlab.app.db.models import Subject, Trial, TrialState
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.normative.sets import (
    NormativeSet,
    normative_set_from_json,
    normative_set_from_trials,
    normative_set_to_json,
)

FOLDER = "normal-sets"
PREFIX = "lab:"
KEY = re.compile(r"^[a-z0-9][a-z0-9-]{0,39}$")


def _folder(data_dir: Path) -> Path:
    return Path(data_dir) / FOLDER


def check_key(key: str) -> str:
    if not KEY.match(key or ""):
        raise GaitlabError(
            f"a normal set's key must be 1–40 lower-case letters, digits or dashes (got {key[:50]!r})"
        )
    return key


def lab_set_keys(data_dir: Path) -> list[str]:
    folder = _folder(data_dir)
    if not folder.is_dir():
        return []
    return sorted(PREFIX + p.stem for p in folder.glob("*.json") if KEY.match(p.stem))


def lab_sets_stamp(data_dir: Path) -> tuple[tuple[str, int, int], ...]:
    folder = _folder(data_dir)
    if not folder.is_dir():
        return ()
    return tuple(sorted((p.name, (st := p.stat()).st_mtime_ns, st.st_size) for p in folder.glob("*.json")))


def load_lab_set(data_dir: Path, key: str) -> NormativeSet:
    path = _folder(data_dir) / f"{check_key(key.removeprefix(PREFIX))}.json"
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GaitlabError(f"there is no lab normal set {key!r}") from None
    normal = normative_set_from_json(document)
    return NormativeSet(
        PREFIX + normal.key,
        normal.title,
        normal.source,
        normal.licence,
        normal.citation,
        normal.bands,
        normal.notes,
    )


def build_lab_set(session: Session, codes: list[str], key: str, title: str) -> NormativeSet:
    """The mean ± SD over every processed walking trial (with a half cycle) of the listed subjects."""
    check_key(key)
    subjects = list(session.scalars(select(Subject).where(Subject.code.in_(codes))))
    missing = sorted(set(codes) - {s.code for s in subjects})
    if missing:
        raise GaitlabError(f"no subject with the code(s) {', '.join(missing)}")
    trials = session.scalars(
        select(Trial).where(
            Trial.subject_id.in_([s.id for s in subjects]),
            Trial.kind == "walk",
            Trial.state == TrialState.processed,
        )
    )
    documents = [t.result for t in trials if t.result]
    return normative_set_from_trials(
        documents, key=key, title=title or key, source=f"this lab's subjects {', '.join(sorted(codes))}"
    )


def save_lab_set(data_dir: Path, normal: NormativeSet) -> Path:
    folder = _folder(data_dir)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{check_key(normal.key)}.json"
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        json.dump(normative_set_to_json(normal), out)
    os.replace(tmp, target)
    return target
