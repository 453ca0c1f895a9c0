"""The study through a running service (`gaitlab study MANIFEST --url URL`, `gaitlab study import
STUDY --url URL`): not yet built."""
from __future__ import annotations

import os

from gaitlab.pipeline.errors import GaitlabError


def token(given: str | None) -> str:
    value = given or os.environ.get("GAITLAB_TOKEN")
    if not value:
        raise GaitlabError("--url needs an API token: --token TOKEN or GAITLAB_TOKEN (gaitlab token create)")
    return value


def run_remote(*args, **kwargs) -> int:
    raise GaitlabError("gaitlab study --url is not available yet; run the study here (without --url)")


def import_study(*args, **kwargs) -> int:
    raise GaitlabError("gaitlab study import is not available yet")
