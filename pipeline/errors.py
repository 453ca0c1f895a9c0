"""The exception types for problems a user can fix, and the one escaping of their text.

    GaitlabError            bad input or an impossible request, with a message written for the user
                            (what is wrong and what to do). The CLI prints it as
                            `gaitlab: error: <message>`; the API answers with problem JSON.
    UnsupportedFile         a GaitlabError: the file is not a trial file gaitlab reads (neither C3D
                            nor Vicon Nexus CSV), or it is damaged (the API answers 422)
    escape_controls(text)   control, bidi and other invisible format characters → visible escapes

Every GaitlabError message is escaped when the error is made, so that text copied from a file
(a cell, a label, a file name) can never reach a terminal, a log or a web page as an escape sequence,
a line break or a right-to-left override: `str(error)` is always one safe line.

Everything else that escapes is a bug: the CLI and the service log it as such.
"""

from __future__ import annotations

import unicodedata

_INVISIBLE = ("Cc", "Cf", "Cs", "Co", "Zl", "Zp")


def escape_controls(text: str) -> str:
    """`text` with every control/format/surrogate character written as `\\xNN` / `\\uNNNN`.

    Idempotent (the escapes are plain characters), so escaping twice changes nothing.
    """
    if text.isprintable():
        return text
    return "".join(_escape(ch) if ch != " " and unicodedata.category(ch) in _INVISIBLE else ch for ch in text)


def _escape(ch: str) -> str:
    code = ord(ch)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


class GaitlabError(Exception):
    """A problem the user can fix; `str(error)` is the one-line message shown to them."""

    def __init__(self, message: object = "", *args: object):
        super().__init__(escape_controls(str(message)), *args)


class UnsupportedFile(GaitlabError):
    """The file is not a C3D or Vicon Nexus CSV trial, or is damaged (HTTP 422)."""
