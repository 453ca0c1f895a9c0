"""The code version stamped on every result and in every idempotency key: the package version and,
when running from a git checkout, the commit (with `+dirty` when the work tree has changes).
`GAITLAB_CODE_VERSION` overrides it (e.g. set by the Docker build)."""

from __future__ import annotations

import functools
import os
import subprocess
from importlib import metadata
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


@functools.cache
def code_version() -> str:
    if os.environ.get("GAITLAB_CODE_VERSION"):
        return os.environ["GAITLAB_CODE_VERSION"]
    try:
        version = metadata.version("gaitlab")
    except metadata.PackageNotFoundError:
        version = "0+unknown"
    commit = _git("rev-parse", "--short=12", "HEAD")
    if not commit:
        return version
    dirty = _git("status", "--porcelain", "--untracked-files=no", "--", "app", "pipeline")
    return f"{version}+g{commit}{'.dirty' if dirty else ''}"


def _git(*args: str) -> str:
    if not (REPO_ROOT / ".git").exists():
        return ""
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO_ROOT), *args], capture_output=True, text=True, timeout=5, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""
