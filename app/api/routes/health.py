"""GET /health: no token needed (load balancers, container health checks, on-call engineers).

Three checks, each "ok" or "down" with a reason. All ok → 200 `{"status": "ok", "health": "ok",
"version", "checks", "database"}`; any "down" → 503, a problem document (its `status` is the
integer 503, as RFC 9457 has it) with `health: "down"`, the same `checks`, and a `detail` naming
the failing checks:
    database   a `SELECT 1` answers
    disk       free space on the data directory's file system ≥ GAITLAB_MIN_FREE_MB
    queue      workers alive (a heartbeat row in `workers` younger than `worker_alive_s`) and
               the oldest runnable queued job's wait; down when jobs wait and no worker is alive
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from sqlalchemy import func, select, text

from gaitlab.app.api.deps import DatabaseDep, SettingsDep
from gaitlab.app.api.problems import PROBLEM_JSON, SLUGS, TITLES, TYPE_BASE, responses
from gaitlab.app.core.config import Settings
from gaitlab.app.core.version import code_version
from gaitlab.app.db.engine import Database
from gaitlab.app.db.models import Job, JobState, WorkerBeat
from gaitlab.app.jobs.outage import disk_free_ok, is_outage

router = APIRouter(tags=["health"])


def worker_alive_s(settings: Settings) -> float:
    """A worker whose last heartbeat is older than this is counted dead (3 heartbeats, ≥ 2 s)."""
    return max(3.0 * settings.heartbeat_s, 2.0)


@router.get("/health", responses=responses(503))
def health(db: DatabaseDep, settings: SettingsDep) -> JSONResponse:
    checks = {"database": {"status": "ok"}, "disk": _disk(settings)}
    try:
        checks["queue"] = _queue(db, settings)
    except Exception as error:
        if is_outage(error) is None:
            raise
        checks["database"] = {"status": "down", "reason": "the database is not reachable"}
        checks["queue"] = {"status": "down", "reason": "unknown while the database is down"}
    down = [name for name, check in checks.items() if check["status"] != "ok"]
    body = {
        "health": "down" if down else "ok",
        "version": code_version(),
        "checks": checks,
        "database": checks["database"]["status"],
    }
    if not down:
        return JSONResponse({"status": "ok", **body})
    reasons = "; ".join(f"{name}: {checks[name]['reason']}" for name in down)
    document = {
        "type": TYPE_BASE + SLUGS[503],
        "title": TITLES[503],
        "status": 503,
        "detail": f"the service is not healthy ({reasons})",
        **body,
    }
    # (the problem's integer `status` must not be overwritten by a health word: a client reading
    # problem documents, schemathesis included, relies on its type)
    return JSONResponse(document, status_code=503, media_type=PROBLEM_JSON, headers={"Retry-After": "10"})


def _disk(settings: Settings) -> dict[str, Any]:
    ok, free = disk_free_ok(settings)
    check = {
        "status": "ok" if ok else "down",
        "free_mb": round(free / 2**20, 1),
        "min_free_mb": settings.min_free_mb,
    }
    if not ok:
        check["reason"] = (
            f"{check['free_mb']:g} MB free on the data directory's disk, under "
            f"{settings.min_free_mb:g} MB (GAITLAB_MIN_FREE_MB)"
        )
    return check


def _aware(moment: datetime | None) -> datetime | None:
    return moment.replace(tzinfo=UTC) if moment and moment.tzinfo is None else moment


def _queue(db: Database, settings: Settings) -> dict[str, Any]:
    now = datetime.now(UTC)
    alive_since = now - timedelta(seconds=worker_alive_s(settings))
    with db.read() as session:
        session.execute(text("SELECT 1"))
        alive = session.scalar(
            select(func.count()).select_from(WorkerBeat).where(WorkerBeat.beat_at >= alive_since)
        )
        waiting = session.execute(
            select(func.count(), func.min(Job.run_after)).where(
                Job.state == JobState.queued, Job.run_after <= now, Job.cancel_requested.is_(False)
            )
        ).one()
    oldest = _aware(waiting[1])
    oldest_s = round((now - oldest).total_seconds(), 1) if oldest else None
    check = {
        "status": "ok",
        "workers_alive": int(alive or 0),
        "queued_runnable": int(waiting[0]),
        "oldest_queued_s": oldest_s,
    }
    if check["workers_alive"] == 0 and oldest_s is not None and oldest_s > worker_alive_s(settings):
        check["status"] = "down"
        check["reason"] = (
            f"{check['queued_runnable']} job(s) waiting (the oldest {oldest_s:g} s) "
            "and no queue worker alive; start `gaitlab worker` or restart `serve`"
        )
    return check
