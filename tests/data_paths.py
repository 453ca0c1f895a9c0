"""Where the real test data lives, and skips that say why (import: `from data_paths import …`)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TEST_DATA = REPO / "tests" / "data"
SHARED = REPO.parent / "shared"
SHARED_REAL = SHARED / "data" / "real"
SHARED_NORMATIVE = SHARED / "data" / "normative"


def real_trial_path(name: str) -> Path:
    """A real C3D by file name: the copy shipped in tests/data, else ../shared/data/real; skip if neither."""
    for folder in (TEST_DATA, SHARED_REAL):
        path = folder / name
        if path.exists():
            return path
    pytest.skip(f"{name} is not shipped in tests/data and ../shared/data/real is absent")


def shared_path(*parts: str) -> Path:
    """A file under ../shared; skip (saying why) when ../shared is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared is not beside this checkout)")
    return path
