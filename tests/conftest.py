"""Shared test fixtures: where the real data lives, and skips that say why."""

from __future__ import annotations

import pytest

from data_paths import (  # noqa: F401  (re-exported for fixtures)
    REPO,
    SHARED,
    SHARED_NORMATIVE,
    SHARED_REAL,
    TEST_DATA,
    real_trial_path,
    shared_path,
)


@pytest.fixture
def real_trial():
    return real_trial_path
