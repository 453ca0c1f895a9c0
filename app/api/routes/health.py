"""GET /health: liveness and database reachability, no token needed (for load balancers)."""
from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from gaitlab.app.api.deps import DatabaseDep
from gaitlab.app.api.problems import responses
from gaitlab.app.core.errors import Unavailable
from gaitlab.app.api.schemas import Health
from gaitlab.app.core.version import code_version

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, responses=responses(503))
def health(db: DatabaseDep) -> dict:
    try:
        with db.read() as session:
            session.execute(text("SELECT 1"))
    except Exception:
        raise Unavailable("the database is not reachable") from None
    return {"status": "ok", "database": "ok", "version": code_version()}
