"""Marker labels → canonical (Plug-in Gait style) names, whatever convention the file uses.

    resolve_markers(trial, user_map=None) -> MarkerSet

Canonical names: LASI RASI LPSI RPSI SACR, LKNE RKNE (lateral femoral epicondyle), LKNM RKNM
(medial epicondyle), LANK RANK (lateral malleolus), LMED RMED (medial malleolus), LHEE RHEE,
LTOE RTOE, LMT1 RMT1 (1st metatarsal head), LMT5 RMT5, LTHI RTHI, LTIB RTIB.

Conventions recognised (case-, separator- and subject-prefix-blind: 'Subject:L.ASIS', 'l asis',
'L_IAS' all normalise to a side and a body of letters): Plug-in Gait (LASI…), ISB/CAST as exported by
Qualisys (L_IAS, L_IPS, L_FLE, L_FME, L_FAL, L_TAM, L_FCC, L_FM1, L_FM2, L_FM5 …), Helen Hayes
(SACR / VSAC), dotted and spelled-out names (L.ASIS, L.PSIS, L.Knee, L.Ankle, L.Heel, L.Toe, 'left
knee', 'sacrum'…), side as a suffix ('ASIS_L'). A marker whose label names a lateral knee/ankle marker
(or nothing) but whose POINT:DESCRIPTIONS entry says "medial" knee/epicondyle or ankle/malleolus is
taken as the medial marker of that joint (files that repeat 'LKNE' for both epicondyles).
A user's map (canonical → label) overrides all of this.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.trial import Trial

SIDED = ("ASI", "PSI", "KNE", "KNM", "ANK", "MED", "HEE", "TOE", "MT1", "MT5", "THI", "TIB")
CANONICAL = tuple(side + base for base in SIDED for side in "LR") + ("SACR",)

# Body of a sided label (side letter/word removed, lower-case, letters and digits only) → base.
_SIDED_ALIASES: dict[str, tuple[str, ...]] = {
    "ASI": ("asi", "asis", "ias", "antsupiliacspine", "antsupiliac", "anteriorsuperioriliacspine"),
    "PSI": ("psi", "psis", "ips", "pis", "postsupiliacspine", "posteriorsuperioriliacspine"),
    "KNE": ("kne", "knee", "fle", "lfe", "knl", "knelat", "kneelat", "latknee", "lateralknee",
            "latepicondyle", "lateralepicondyle", "latfemepicondyle", "kneelateral"),
    "KNM": ("knm", "kne2", "kmed", "mkne", "mkn", "knem", "kneem", "knemed", "kneemed", "medknee", "medialknee", "fme", "mfe",
            "kneemedial", "medepicondyle", "medialepicondyle", "medfemepicondyle"),
    "ANK": ("ank", "ankle", "fal", "lmal", "ankl", "anklat", "anklelat", "latmal", "latmalleolus",
            "lateralmalleolus", "anklelateral"),
    "MED": ("med", "tam", "mmal", "ankm", "mank", "ankme", "ankm2", "ankmed", "anklemed", "medmal", "medmalleolus",
            "medialmalleolus", "anklemedial", "ank2", "mma"),
    "HEE": ("hee", "heel", "fcc", "cal", "calc", "calcaneus"),
    "TOE": ("toe", "fm2", "mt2", "toetip", "fm2h"),
    "MT1": ("mt1", "fm1", "met1", "mth1", "mh1", "fmh1", "1stmet", "firstmet", "toe1", "mt1h"),
    "MT5": ("mt5", "fm5", "met5", "mth5", "mh5", "vmh", "5thmet", "fifthmet", "mt5h"),
    "THI": ("thi", "thigh", "thighwand"),
    "TIB": ("tib", "tibia", "shank", "tibiawand", "shankwand"),
}
_SACRUM_ALIASES = ("sacr", "sacrum", "vsac", "sac", "sacral", "sacralwand", "midpsis", "midpsi")
_SIDE_WORDS = {"l": "L", "left": "L", "r": "R", "right": "R"}
REQUIRED_HELP = ("LASI RASI, (LPSI and RPSI) or SACR, LKNE RKNE, LANK RANK, LHEE RHEE, "
                 "and LTOE or LMT1 on each side")


@dataclass(frozen=True)
class MarkerSet:
    """The markers a trial offers under canonical names.

    `labels`: canonical → label as found in the file (the document's `markers_used`);
    `positions_mm`: canonical → (n_frames, 3) lab frame, NaN for gaps.
    """

    labels: dict[str, str]
    positions_mm: dict[str, np.ndarray]
    notes: tuple[str, ...] = field(default=())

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
            return _SIDE_WORDS[prefix], word[len(prefix):]
    return None, word


def canonical_for_label(label: str) -> str | None:
    """The canonical name a file label stands for, or None (see the module docstring)."""
    side, body = normalise_label(label)
    whole = "".join(t for t in re.split(r"[^a-z0-9]+", label.split(":")[-1].lower()) if t)
    if whole in _SACRUM_ALIASES:
        return "SACR"
    if side is None:
        return None
    for base, aliases in _SIDED_ALIASES.items():
        if body in aliases:
            return side + base
    return None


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
            raise GaitlabError(f"marker map: {canonical!r} is not a canonical marker name; use one of "
                               f"{', '.join(CANONICAL)}")
        if not isinstance(label, str):
            raise GaitlabError(f"marker map: the label for {canonical} must be a string, got {label!r}")
        index = _find_label(trial, label)
        if index is None:
            raise GaitlabError(f"marker map: label {label!r} (for {canonical}) is not in the file; "
                               f"its labels are {', '.join(trial.marker_labels)}")
        chosen[canonical] = index
    return chosen


def resolve_markers(trial: Trial, user_map: dict[str, str] | None = None) -> MarkerSet:
    """Find the canonical markers in `trial`; GaitlabError when a required one is missing.

    Among several file markers for one canonical name the one with the most valid frames wins
    (ties: first in the file). A marker with no valid frame counts as missing.
    """
    chosen = _user_indices(trial, user_map or {})
    notes: list[str] = []
    taken = set(chosen.values())
    for canonical, indices in _auto_candidates(trial).items():
        if canonical in chosen:
            continue
        free = [i for i in indices if i not in taken]
        if not free:
            continue
        best = max(free, key=lambda i: (_valid_frames(trial, i), -i))
        if len(free) > 1:
            notes.append(f"{canonical}: several labels fit ({', '.join(trial.marker_labels[i] for i in free)}); "
                         f"used {trial.marker_labels[best]!r}, the one with the most valid frames")
        chosen[canonical] = best
        taken.add(best)
    empty = [c for c, i in chosen.items() if _valid_frames(trial, i) == 0]
    for canonical in empty:
        notes.append(f"{canonical} ({trial.marker_labels[chosen[canonical]]!r}) has no valid frame; ignored")
        del chosen[canonical]
    order = {name: k for k, name in enumerate(CANONICAL)}
    labels = {c: trial.marker_labels[i] for c, i in sorted(chosen.items(), key=lambda kv: order[kv[0]])}
    positions = {c: np.array(trial.markers_mm[:, chosen[c], :], dtype=float) for c in labels}   # copies
    markers = MarkerSet(labels=labels, positions_mm=positions, notes=tuple(notes))
    _check_required(markers, trial, empty)
    return markers


def missing_required(markers: MarkerSet) -> list[str]:
    """Canonical names (or alternatives 'LTOE or LMT1') still needed for the sagittal pipeline."""
    missing = [n for n in ("LASI", "RASI", "LKNE", "RKNE", "LANK", "RANK", "LHEE", "RHEE") if not markers.has(n)]
    if not (markers.has("LPSI") and markers.has("RPSI")) and not markers.has("SACR"):
        missing.append("LPSI and RPSI, or SACR")
    for side in "LR":
        if not markers.has(side + "TOE") and not markers.has(side + "MT1"):
            missing.append(f"{side}TOE or {side}MT1")
    return missing


def _check_required(markers: MarkerSet, trial: Trial, empty: list[str]) -> None:
    missing = missing_required(markers)
    if not missing:
        return
    found = ", ".join(trial.marker_labels[:60]) + (" …" if len(trial.marker_labels) > 60 else "")
    hint = f" ({', '.join(empty)} present but never seen)" if empty else ""
    raise GaitlabError(f"required marker(s) missing: {'; '.join(missing)}{hint}. The file's labels are: "
                       f"{found or '(none)'}. Map them with --markers MAP.json, a JSON object of canonical "
                       f"name → label, e.g. {{\"LASI\": \"L_IAS\"}}; needed: {REQUIRED_HELP}")
