"""Text from trial files (labels, descriptions, event names, CSV cells) made safe ONCE, at the file
boundary: nothing that leaves `pipeline.io` holds a lone surrogate, a control or a bidi character.

    decode_bytes(raw) -> str       UTF-8 (BOM dropped); bytes that are not UTF-8 → U+FFFD
    clean_text(text) -> str        a str from a native reader (ezc3d hands undecodable bytes over
                                   as lone surrogates, Python's 'surrogateescape') re-decoded as
                                   bytes; then control, bidi and other invisible format characters
                                   removed (tab/newline → space), ends stripped
    clean_texts(texts) -> tuple

The Latin-1 byte 0xC9 ('É' in Latin-1, invalid alone in UTF-8) becomes U+FFFD; so do the bytes
ff 80 ff. Whole CSV files that are not UTF-8 are decoded as Windows-1252/Latin-1 by the CSV reader
(a file-wide choice, as Windows Nexus writes them); their cells then pass through `clean_text`.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Iterable

_REMOVE = ("Cc", "Cf", "Cs", "Co", "Cn")
_SPACES = "\t\n\r\x0b\x0c\u2028\u2029\x85"


def decode_bytes(raw: bytes) -> str:
    """UTF-8 text of `raw` (a leading BOM dropped); undecodable bytes become U+FFFD."""
    return raw.decode("utf-8-sig", errors="replace")


def clean_text(text: str) -> str:
    """See the module docstring; '' for None."""
    if text is None:
        return ""
    text = str(text)
    if any("\ud800" <= ch <= "\udfff" for ch in text):
        text = decode_bytes(b"".join(_as_bytes(ch) for ch in text))
    if text.isprintable():
        return text.strip()
    kept = (" " if ch in _SPACES else "" if unicodedata.category(ch) in _REMOVE else ch for ch in text)
    return "".join(kept).strip()


def _as_bytes(ch: str) -> bytes:
    """A 'surrogateescape' surrogate (U+DC80–U+DCFF) → the byte it stands for; another lone
    surrogate → U+FFFD; any other character → its UTF-8."""
    if "\udc80" <= ch <= "\udcff":
        return bytes([ord(ch) - 0xDC00])
    if "\ud800" <= ch <= "\udfff":
        return "\ufffd".encode()
    return ch.encode("utf-8")


def clean_texts(texts: Iterable[str]) -> tuple[str, ...]:
    return tuple(clean_text(text) for text in texts)
