"""Where a command's output goes: stdout, or a file written atomically."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from gaitlab.pipeline.errors import GaitlabError


def write_output(text: str, output: str | None) -> None:
    """To stdout, or atomically to `output` (a temporary file renamed into place)."""
    if output is None:
        sys.stdout.write(text + "\n")
        return
    write_bytes((text + "\n").encode("utf-8"), output)


def write_bytes(data: bytes, output: str) -> None:
    """Atomically to `output` (a temporary file renamed into place): never a half-written file."""
    target = Path(output)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        temporary.write_bytes(data)
        os.replace(temporary, target)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise GaitlabError(f"cannot write {output}: {error.strerror}") from None
