"""Text the service stores or serialises is always valid, printable Unicode.

A job's error or result may carry text from a hostile or old file (a Latin-1 byte decoded with
`surrogateescape` gives a lone surrogate such as '\\udcc9'; control and bidirectional-override
characters can spoof what a reader sees). UTF-8 cannot encode a lone surrogate, so storing one
(SQLite's TEXT, PostgreSQL's json) or sending one (a JSON response) raises. The queue passes every
error and result through `safe_json` before storing it, and the routes pass what they read
through it before answering, so old rows cannot break a response either.

    safe_text(text) -> str      lone surrogates → U+FFFD; C0/C1 controls (but tab, newline) and
                                bidi controls removed
    safe_json(value) -> value   a copy with every string (keys too) made safe and non-finite
                                floats (NaN, ±inf: JSON has none, PostgreSQL refuses them) as None
"""

from __future__ import annotations

import math
import re
from typing import Any

REPLACEMENT = "\ufffd"
_SURROGATE = re.compile("[\ud800-\udfff]")
# C0 controls except tab/newline/CR, DEL, C1 controls; bidi embedding/override/isolate marks.
_UNSAFE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def safe_text(text: str) -> str:
    """`text` with lone surrogates replaced by U+FFFD and control/bidi characters removed."""
    if text.isascii() and text.isprintable():
        return text
    return _UNSAFE.sub("", _SURROGATE.sub(REPLACEMENT, text))


def safe_json(value: Any) -> Any:
    """A JSON-storable copy: strings made safe (`safe_text`), non-finite floats as None, tuples
    as lists, dict keys as safe strings."""
    if isinstance(value, str):
        return safe_text(value)
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {safe_text(str(k)): safe_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [safe_json(v) for v in value]
    return value
