"""Job kinds for the queue's contract tests (never in the product's table): noop, sleep, crash,
record. Importing this module registers them; worker subprocesses import it through
GAITLAB_JOB_KIND_MODULES=queue_kinds (svc_helpers.start_worker sets it, with tests/ on PYTHONPATH).
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from gaitlab.app.jobs import steps
from gaitlab.app.jobs.kinds import JobKind, Policy
from gaitlab.pipeline.errors import GaitlabError

MODULE = "queue_kinds"


class AnyPayload(BaseModel):
    """Test payloads are free-form."""

    model_config = ConfigDict(extra="allow", frozen=True)


def _pass(session, payload: AnyPayload, ctx) -> dict:
    return payload.model_dump()


def _noop(data: dict, progress) -> dict:
    return {"echo": data}


def _mark(data: dict, what: str) -> None:
    """Leave evidence that this execution happened (queue tests count these files)."""
    folder = data.get("marker_dir")
    if folder:
        name = f"{data.get('tag', 'job')}.{what}.{os.getpid()}.{time.monotonic_ns()}"
        Path(folder, name).touch()


def _sleep(data: dict, progress) -> dict:
    _mark(data, "start")
    seconds = data.get("seconds", 1.0)
    count = max(1, int(seconds / 0.05))
    for step in range(count):
        time.sleep(seconds / count)
        progress((step + 1) / count)
    _mark(data, "done")
    return {"slept_s": seconds}


def _crash(data: dict, progress) -> dict:
    how = data.get("how", "segv")
    if how == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    if how == "memory":
        blocks = [bytearray(64 << 20) for _ in range(1 << 12)]  # 256 GB: hits the memory limit
        return {"blocks": len(blocks)}
    if how == "hang":
        time.sleep(1e6)
    if how == "user":
        raise GaitlabError("a user-fixable problem (test)")
    if how == "text":  # a failure whose reason has a lone surrogate, as a Latin-1 label gives
        # (JobFailure: GaitlabError would escape it when made; the queue must cope on its own)
        raise steps.JobFailure("marker 'RH\udcc9E' \u202eevil\x07 is not in the file")
    raise RuntimeError("a bug inside the job (test)")


def _record(data: dict, progress) -> dict:
    _mark(data, "run")
    if data.get("text"):
        return {"label": "L\udcff\udc80\udcff", "nan": float("nan")}
    return {"recorded": True}


def _store_value(session, job, payload, value: dict) -> dict:
    return value


NOOP = JobKind("noop", AnyPayload, Policy(quota=2))
SLEEP = JobKind("sleep", AnyPayload)
CRASH = JobKind("crash", AnyPayload)
RECORD = JobKind("record", AnyPayload)

for _kind, _compute in ((NOOP, _noop), (SLEEP, _sleep), (CRASH, _crash), (RECORD, _record)):
    if _kind.name not in steps.STEPS:
        steps.register(_kind, _pass, _compute, _store_value)
