"""A study's manifest → its subjects (`SubjectDocument`s with absolute paths).

Three forms (docs/study.md):
- CSV, one row per subject: `subject` (or `id`), `height_m`, `mass_kg`, `static` (optional),
  `trial` or `trials` (several walking trials separated by `;`, the first is fitted), optional
  `markers` (a JSON file of canonical name → label) and `femur_m`, `tibia_m`, `foot_m`, `toe_m`
  (segment lengths overriding those measured).
- JSON: a list of `gaitlab.subject.v1` documents, or `{"subjects": [...]}`.
- A folder with one folder per subject, each holding a `subject.json` (gaitlab.subject.v1; without
  `trials`, every C3D / Nexus CSV file there but its `static` is a walking trial, in name order).
Relative paths are relative to the manifest's folder (to the subject's folder for a folder study).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from gaitlab.pipeline.documents.fit import SubjectDocument, resolve_paths, subject_document
from gaitlab.pipeline.errors import GaitlabError

MAX_MANIFEST_BYTES = 20_000_000
TRIAL_SUFFIXES = (".c3d", ".csv")
LENGTH_COLUMNS = {"femur_m": "femur", "tibia_m": "tibia", "foot_m": "foot", "toe_m": "toe"}


def read_manifest(path: str | Path) -> list[SubjectDocument]:
    """The study's subjects, validated, with absolute paths; GaitlabError saying what is wrong."""
    source = Path(path)
    if source.is_dir():
        subjects = _from_folder(source)
    elif not source.is_file():
        raise GaitlabError(
            f"manifest {path} does not exist; give a CSV or JSON manifest or a folder "
            "with one folder per subject"
        )
    elif source.stat().st_size > MAX_MANIFEST_BYTES:
        raise GaitlabError(f"manifest {path} is larger than 20 MB; it should list subjects, not hold data")
    elif source.suffix.lower() == ".json":
        subjects = _from_json(source)
    else:
        subjects = _from_csv(source)
    if not subjects:
        raise GaitlabError(f"manifest {path} lists no subject")
    _check(subjects, source)
    return subjects


def _check(subjects: list[SubjectDocument], source: Path) -> None:
    seen: set[str] = set()
    for s in subjects:
        if s.id in seen:
            raise GaitlabError(
                f"manifest {source}: subject {s.id!r} is listed twice; give each subject one row"
            )
        seen.add(s.id)


def _subject(raw: dict[str, Any], base: Path, where: str) -> SubjectDocument:
    try:
        return subject_document(resolve_paths(raw, base))
    except GaitlabError as error:
        raise GaitlabError(f"{where}: {error}") from None


def _from_json(source: Path) -> list[SubjectDocument]:
    try:
        data = json.loads(source.read_text(encoding="utf-8", errors="replace"))
    except json.JSONDecodeError as error:
        raise GaitlabError(
            f"manifest {source} is not valid JSON ({error.msg} at line {error.lineno})"
        ) from None
    rows = data.get("subjects") if isinstance(data, dict) else data
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise GaitlabError(
            f'manifest {source} must hold a list of gaitlab.subject.v1 objects (or {{"subjects": [...]}})'
        )
    return [_subject(r, source.parent, f"manifest {source}, subject {i + 1}") for i, r in enumerate(rows)]


def _from_csv(source: Path) -> list[SubjectDocument]:
    text = source.read_text(encoding="utf-8-sig", errors="replace")
    reader = csv.DictReader(text.splitlines())
    columns = set(reader.fieldnames or [])
    missing = {"height_m", "mass_kg"} - columns
    if missing or not ({"subject", "id"} & columns) or not ({"trial", "trials"} & columns):
        raise GaitlabError(
            f"manifest {source}: a CSV manifest needs the columns subject, height_m, mass_kg "
            f"and trial (found {', '.join(sorted(columns)) or 'none'})"
        )
    return [
        _subject(_csv_row(row, source), source.parent, f"manifest {source}, line {n + 2}")
        for n, row in enumerate(reader)
    ]


def _csv_row(row: dict[str, str], source: Path) -> dict[str, Any]:
    cell = {k: (v or "").strip() for k, v in row.items() if k}
    trials = [t.strip() for t in (cell.get("trials") or cell.get("trial") or "").split(";") if t.strip()]
    raw: dict[str, Any] = {
        "schema": "gaitlab.subject.v1",
        "id": cell.get("subject") or cell.get("id"),
        "height_m": _number(cell.get("height_m")),
        "mass_kg": _number(cell.get("mass_kg")),
        "trials": trials,
    }
    if cell.get("static"):
        raw["static"] = cell["static"]
    lengths = {name: _number(cell[col]) for col, name in LENGTH_COLUMNS.items() if cell.get(col)}
    if lengths:
        raw["segment_lengths_m"] = lengths
    if cell.get("markers"):
        raw["markers"] = _marker_map(source.parent / cell["markers"])
    return raw


def _number(text: str | None) -> float | str | None:
    try:
        return float(text) if text else None
    except ValueError:
        return text  # the subject document says which field is not a number


def _marker_map(path: Path) -> dict[str, str]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise GaitlabError(f"marker map {path} cannot be read as JSON ({error})") from None
    if not isinstance(data, dict):
        raise GaitlabError(f"marker map {path} must be a JSON object of canonical name → label")
    return data


def _from_folder(root: Path) -> list[SubjectDocument]:
    folders = sorted(p for p in root.iterdir() if p.is_dir() and (p / "subject.json").is_file())
    if not folders:
        raise GaitlabError(f"folder {root} has no subject folders (each needs a subject.json)")
    out = []
    for folder in folders:
        try:
            raw = json.loads((folder / "subject.json").read_text(encoding="utf-8"))
        except json.JSONDecodeError as error:
            raise GaitlabError(f"{folder / 'subject.json'} is not valid JSON ({error.msg})") from None
        if isinstance(raw, dict) and not raw.get("trials"):
            static = raw.get("static")
            raw["trials"] = [
                p.name
                for p in sorted(folder.iterdir())
                if p.suffix.lower() in TRIAL_SUFFIXES and p.name != static
            ]
        out.append(_subject(raw, folder, str(folder / "subject.json")))
    return out
