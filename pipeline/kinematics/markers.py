"""Marker labels → canonical (Plug-in Gait style) names, whatever convention the file uses.

    resolve_markers(trial, user_map=None) -> MarkerSet      (.labels, .positions_mm, .convention)
    forefoot_names(markers, side) -> (toe, met)             the toe, else another forefoot marker
    foot_notes(markers) -> warnings                         no heel marker; toe replaced

Required: the pelvis (LASI RASI and LPSI RPSI or SACR), the knees and ankles (lateral markers),
and a forefoot marker per side. A trial without heel markers (or whose heel markers are never seen)
still processes: what needs the heel is absent, with a warning (`foot_notes`).

Canonical names: LASI RASI LPSI RPSI SACR, LKNE RKNE (lateral femoral epicondyle), LKNM RKNM
(medial epicondyle), LANK RANK (lateral malleolus), LMED RMED (medial malleolus), LHEE RHEE,
LTOE RTOE, LMT1 RMT1 (1st metatarsal head), LMT5 RMT5, LTHI RTHI, LTIB RTIB.

Which label is which comes from ONE table, `marker_conventions.CONVENTIONS` (Plug-in Gait, Helen
Hayes / Motion Analysis, CAST / ISB (Qualisys), BTS / Davis, Codamotion, Cleveland / Visual3D,
spelled-out names), case-, separator- and subject-prefix-blind: 'Subject:L.ASIS', 'l asis',
'L_IAS', 'ASIS_R' all normalise to a side and a body. The convention that names the most of the
markers used is the trial's `convention` (named in the trial document). A marker whose label names
a lateral knee/ankle marker (or nothing) but whose POINT:DESCRIPTIONS entry says "medial"
knee/epicondyle or ankle/malleolus is taken as the medial marker of that joint (files that repeat
'LKNE' for both epicondyles).

Several labels for one canonical marker: the one with the most valid frames is used (a note says
so); two that fit equally (same number of valid frames) are an error naming both and the
`--markers` line that settles it. A user's map (canonical → label) overrides all of this.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.marker_conventions import SIDED, SPELLED_OUT, UNSIDED, body_index

CANONICAL = tuple(side + base for base in SIDED for side in "LR") + UNSIDED
FOREFOOT_ORDER = ("TOE", "MT1", "MT5")  # the toe, else another forefoot marker
_BODIES = body_index()
_SIDE_WORDS = {"l": "L", "left": "L", "r": "R", "right": "R"}
REQUIRED_HELP = (
    "LASI RASI, (LPSI and RPSI) or SACR, LKNE RKNE, LANK RANK, and LTOE, LMT1 or "
    "LMT5 on each side (LHEE RHEE when the file has them)"
)


@dataclass(frozen=True)
class MarkerSet:
    """The markers a trial offers under canonical names.

    `labels`: canonical → label as found in the file (the document's `markers_used`);
    `positions_mm`: canonical → (n_frames, 3) lab frame, NaN for gaps.
    """

    labels: dict[str, str]
    positions_mm: dict[str, np.ndarray]
    notes: tuple[str, ...] = field(default=())
    convention: str | None = None  # e.g. "Plug-in Gait"; None when no table convention fits

    def has(self, name: str) -> bool:
        """True when the canonical marker was found and has at least one valid frame."""
        return name in self.positions_mm

    def get(self, name: str) -> np.ndarray:
        """(n_frames, 3) positions of a canonical marker; GaitlabError naming the known ones if absent."""
        if name not in self.positions_mm:
            raise GaitlabError(f"marker {name} is not in this trial; it has {', '.join(sorted(self.labels))}")
        return self.positions_mm[name]


def normalise_label(label: str) -> tuple[str | None, str]:
    """'Subj:L.ASIS' → ('L', 'asis'); 'sacrum' → (None, 'sacrum'); 'ASIS_R' → ('R', 'asis')."""
    text = label.split(":")[-1].strip().lower()
    tokens = [t for t in re.split(r"[^a-z0-9]+", text) if t]
    if not tokens:
        return None, ""
    if len(tokens) > 1 and tokens[0] in _SIDE_WORDS:
        return _SIDE_WORDS[tokens[0]], "".join(tokens[1:])
    if len(tokens) > 1 and tokens[-1] in _SIDE_WORDS:
        return _SIDE_WORDS[tokens[-1]], "".join(tokens[:-1])
    word = tokens[0] if len(tokens) == 1 else "".join(tokens)
    for prefix in ("left", "right", "l", "r"):
        if word.startswith(prefix) and len(word) > len(prefix):
            return _SIDE_WORDS[prefix], word[len(prefix) :]
    return None, word


def canonical_for_label(label: str) -> str | None:
    """The canonical name a file label stands for, or None (the table in `marker_conventions`)."""
    return _lookup(label)[0]


def conventions_for_label(label: str) -> tuple[str, ...]:
    """The conventions whose table lists this label ('spelled out' names none)."""
    return _lookup(label)[1]


def _lookup(label: str) -> tuple[str | None, tuple[str, ...]]:
    whole = "".join(t for t in re.split(r"[^a-z0-9]+", label.split(":")[-1].lower()) if t)
    if (False, whole) in _BODIES:
        base, names = _BODIES[(False, whole)]
        return base, names
    side, body = normalise_label(label)
    if side is None or (True, body) not in _BODIES:
        return None, ()
    base, names = _BODIES[(True, body)]
    return side + base, names


def canonical_from_description(description: str, label_guess: str | None) -> str | None:
    """A medial knee/ankle marker recognised from its POINT:DESCRIPTIONS text, else None."""
    text = description.lower()
    if not re.search(r"\bmed(ial)?\b", text):
        return None
    side = label_guess[0] if label_guess else None
    if re.search(r"\bleft\b|^l\b", text):
        side = "L"
    elif re.search(r"\bright\b|^r\b", text):
        side = "R"
    if side is None:
        return None
    if re.search(r"knee|epicondyl|condyl|femor", text):
        return side + "KNM"
    if re.search(r"ankle|malleol", text):
        return side + "MED"
    return None


def _auto_candidates(trial: Trial) -> dict[str, list[int]]:
    """canonical → indices of file markers that could be it, in file order."""
    candidates: dict[str, list[int]] = {}
    descriptions = tuple(trial.marker_descriptions) + ("",) * len(trial.marker_labels)
    for index, label in enumerate(trial.marker_labels):
        guess = canonical_for_label(label)
        if guess is None or guess[1:] in ("KNE", "ANK"):
            medial = canonical_from_description(descriptions[index], guess)
            guess = medial or guess
        if guess is not None:
            candidates.setdefault(guess, []).append(index)
    return candidates


def _valid_frames(trial: Trial, index: int) -> int:
    return int(np.all(np.isfinite(trial.markers_mm[:, index, :]), axis=1).sum())


def _find_label(trial: Trial, label: str) -> int | None:
    """Index of a user-given label: exact, then case-blind, then ignoring a subject prefix."""
    labels = trial.marker_labels
    if label in labels:
        return labels.index(label)
    lowered = [lab.lower() for lab in labels]
    if label.lower() in lowered:
        return lowered.index(label.lower())
    bare = [lab.split(":")[-1].strip().lower() for lab in labels]
    if label.split(":")[-1].strip().lower() in bare:
        return bare.index(label.split(":")[-1].strip().lower())
    return None


def _user_indices(trial: Trial, user_map: dict[str, str]) -> dict[str, int]:
    chosen: dict[str, int] = {}
    for canonical, label in user_map.items():
        if canonical not in CANONICAL:
            raise GaitlabError(
                f"marker map: {canonical!r} is not a canonical marker name; use one of {', '.join(CANONICAL)}"
            )
        if not isinstance(label, str):
            raise GaitlabError(f"marker map: the label for {canonical} must be a string, got {label!r}")
        index = _find_label(trial, label)
        if index is None:
            raise GaitlabError(
                f"marker map: label {label!r} (for {canonical}) is not in the file; "
                f"its labels are {', '.join(trial.marker_labels)}"
            )
        chosen[canonical] = index
    return chosen


def resolve_markers(trial: Trial, user_map: dict[str, str] | None = None) -> MarkerSet:
    """Find the canonical markers in `trial`; GaitlabError when a required one is missing
    or two labels fit one canonical marker equally (module docstring)."""
    chosen = _user_indices(trial, user_map or {})
    notes: list[str] = []
    taken = set(chosen.values())
    for canonical, indices in _auto_candidates(trial).items():
        free = [i for i in indices if i not in taken]
        if canonical in chosen or not free:
            continue
        best = _best_candidate(trial, canonical, free, notes)
        chosen[canonical] = best
        taken.add(best)
    empty = [c for c, i in chosen.items() if _valid_frames(trial, i) == 0]
    for canonical in empty:
        notes.append(f"{canonical} ({trial.marker_labels[chosen[canonical]]!r}) has no valid frame; ignored")
        del chosen[canonical]
    order = {name: k for k, name in enumerate(CANONICAL)}
    labels = {c: trial.marker_labels[i] for c, i in sorted(chosen.items(), key=lambda kv: order[kv[0]])}
    positions = {c: np.array(trial.markers_mm[:, chosen[c], :], dtype=float) for c in labels}  # copies
    markers = MarkerSet(
        labels=labels, positions_mm=positions, notes=tuple(notes), convention=_convention(labels)
    )
    _check_required(markers, trial, empty)
    return markers


def _best_candidate(trial: Trial, canonical: str, free: list[int], notes: list[str]) -> int:
    """The label with the most valid frames; a tie of two seen labels is the user's to settle."""
    ranked = sorted(free, key=lambda i: (-_valid_frames(trial, i), i))
    best = ranked[0]
    if len(ranked) > 1:
        runner_up = ranked[1]
        if _valid_frames(trial, best) == _valid_frames(trial, runner_up) > 0:
            a, b = trial.marker_labels[best], trial.marker_labels[runner_up]
            raise GaitlabError(
                f"marker {canonical}: two labels fit equally, {a!r} ({_describe(a)}) and {b!r} "
                f"({_describe(b)}), both seen in {_valid_frames(trial, best)} frames; say which "
                f'with --markers MAP.json holding {{"{canonical}": "{a}"}} '
                f'(or {{"{canonical}": "{b}"}})'
            )
        notes.append(
            f"{canonical}: several labels fit ({', '.join(trial.marker_labels[i] for i in free)}); "
            f"used {trial.marker_labels[best]!r}, the one with the most valid frames"
        )
    return best


def _describe(label: str) -> str:
    names = [n for n in conventions_for_label(label) if n != SPELLED_OUT]
    return (
        " / ".join(names)
        if names
        else "by its description"
        if not canonical_for_label(label)
        else "a spelled-out name"
    )


def _convention(labels: dict[str, str]) -> str | None:
    """The table convention that names the most of the labels used (ties: all of them, joined)."""
    counts: dict[str, int] = {}
    for label in labels.values():
        for name in conventions_for_label(label):
            if name != SPELLED_OUT:
                counts[name] = counts.get(name, 0) + 1
    if not counts:
        return None
    top = max(counts.values())
    return " / ".join(name for name, count in counts.items() if count == top)


def forefoot_names(markers: MarkerSet, side: str) -> tuple[str | None, str | None]:
    """(toe, met) canonical names for side 'L'/'R': toe = TOE, else MT1, else MT5; met = MT1,
    else TOE, else MT5; None when the side has no forefoot marker."""
    positions = markers.positions_mm
    present = [side + base for base in FOREFOOT_ORDER if side + base in positions]
    if not present:
        return None, None
    met = side + "MT1" if side + "MT1" in positions else present[0]
    return present[0], met


def foot_notes(markers: MarkerSet) -> list[str]:
    """One warning per side without a (seen) heel marker, and per side whose toe marker is
    replaced by another forefoot marker."""
    notes = [
        f"{side}HEE: no heel marker (or never seen): the heel point is absent, and so are "
        "what needs it (kinematic foot contacts, the clinical foot angle, heel-based step and "
        "stride lengths); plate contacts use the ankle→toe line; everything else is computed"
        for side in "LR"
        if not markers.has(side + "HEE")
    ]
    for side in "LR":
        toe, _ = forefoot_names(markers, side)
        if toe is not None and toe != side + "TOE":
            notes.append(
                f"{side}TOE: no toe marker; the toe is {toe} ({markers.labels[toe]!r}), "
                "another forefoot marker (toe-off timing and foot length use it)"
            )
    return notes


def missing_required(markers: MarkerSet) -> list[str]:
    """Canonical names (or alternatives 'LTOE, LMT1 or LMT5') still needed for processing."""
    missing = [n for n in ("LASI", "RASI", "LKNE", "RKNE", "LANK", "RANK") if not markers.has(n)]
    if not (markers.has("LPSI") and markers.has("RPSI")) and not markers.has("SACR"):
        missing.append("LPSI and RPSI, or SACR")
    for side in "LR":
        if forefoot_names(markers, side)[0] is None:
            missing.append(f"{side}TOE, {side}MT1 or {side}MT5")
    return missing


def _check_required(markers: MarkerSet, trial: Trial, empty: list[str]) -> None:
    missing = missing_required(markers)
    if not missing:
        return
    found = ", ".join(trial.marker_labels[:60]) + (" …" if len(trial.marker_labels) > 60 else "")
    hint = f" ({', '.join(empty)} present but never seen)" if empty else ""
    raise GaitlabError(
        f"required marker(s) missing: {'; '.join(missing)}{hint}. The file's labels are: "
        f"{found or '(none)'}. Map them with --markers MAP.json, a JSON object of canonical "
        f'name → label, e.g. {{"LASI": "L_IAS"}}; needed: {REQUIRED_HELP}'
    )
