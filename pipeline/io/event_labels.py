"""Gait-event labels as the common capture and analysis programs write them: ONE table.

    file_event(label, context) -> (side, kind) | None

C3D `EVENT:LABELS`/`EVENT:CONTEXTS` and the Nexus CSV Events section both go through here.
A label is normalised (case, separators `_ . - space`, a `Subject:` prefix) and read as a kind
word, optionally with the side in it (`LHS`, `R_TO`, `Left Foot Strike`, `RFS`, `foot off right`);
otherwise the context gives the side (`Left`/`Right`/`L`/`R`). A side in the label that contradicts
the context, or no side at all, is not an event gaitlab can use (the reader lists it as skipped).

Conventions covered: Vicon Nexus / Plug-in Gait (`Foot Strike`, `Foot Off` with context Left or
Right), Visual3D (`LHS`, `RHS`, `LTO`, `RTO`, `LON`/`LOFF`), Qualisys/QTM and OpenSim-style
(`Left Heel Strike`, `RHS`, `L_FS`, `R_FO`), Motion Analysis/Cortex and BTS (`Initial Contact`,
`Toe Off`, `IC`, `FO`, `FC`), and the spelled-out forms (`Heel Contact`, `Foot Contact`).
"""

from __future__ import annotations

import re

from gaitlab.pipeline.io.trial import EventKind, Side

KIND_WORDS: dict[str, EventKind] = {
    **dict.fromkeys(
        (
            "foot strike",
            "heel strike",
            "foot contact",
            "heel contact",
            "initial contact",
            "foot on",
            "strike",
            "contact",
            "hs",
            "fs",
            "ic",
            "fc",
            "hc",
            "on",
        ),
        "foot_contact",
    ),
    **dict.fromkeys(
        ("foot off", "toe off", "toeoff", "foot lift", "final contact", "off", "to", "fo", "tf"), "toe_off"
    ),
}
SIDE_WORDS: dict[str, Side] = {"left": "left", "l": "left", "right": "right", "r": "right"}


def normalise(text: str) -> str:
    """'Subject:L_Foot-Strike' → 'l foot strike'."""
    bare = text.split(":")[-1].lower()
    return " ".join(token for token in re.split(r"[^a-z0-9]+", bare) if token)


def file_event(label: str, context: str = "") -> tuple[Side, EventKind] | None:
    """The side and kind an event label (with its context) stands for, or None (module docstring)."""
    words = normalise(label)
    context_side = SIDE_WORDS.get(normalise(context))
    label_side, kind = _kind_with_side(words)
    if kind is None:
        return None
    if label_side and context_side and label_side != context_side:
        return None
    side = label_side or context_side
    return (side, kind) if side else None


def _kind_with_side(words: str) -> tuple[Side | None, EventKind | None]:
    if words in KIND_WORDS:
        return None, KIND_WORDS[words]
    tokens = words.split(" ")
    for side_token, rest in ((tokens[0], tokens[1:]), (tokens[-1], tokens[:-1])):
        if len(tokens) > 1 and side_token in SIDE_WORDS and " ".join(rest) in KIND_WORDS:
            return SIDE_WORDS[side_token], KIND_WORDS[" ".join(rest)]
    compact = words.replace(" ", "")
    for prefix in ("left", "right", "l", "r"):
        rest_text = compact[len(prefix) :]
        if compact.startswith(prefix) and rest_text in _COMPACT_KINDS:
            return SIDE_WORDS[prefix], _COMPACT_KINDS[rest_text]
    return None, None


_COMPACT_KINDS: dict[str, EventKind] = {word.replace(" ", ""): kind for word, kind in KIND_WORDS.items()}
