"""Regressions: POST /regressions → 202 {job_id, regression_id}, GET /regressions/{id}."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path

from gaitlab.app.api.deps import ReadSession, SettingsDep, WriteSession, require
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import (
    MAX_ID,
    RegressionAccepted,
    RegressionOut,
    RegressionRequest,
)
from gaitlab.app.core.errors import NotFound
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.db.models import Job, Regression
from gaitlab.app.jobs.kinds import REGRESSION, RegressionJob
from gaitlab.app.services.regress import check_tolerance

router = APIRouter(tags=["regressions"], responses=responses(400, 401, 403, 422))


@router.post(
    "/regressions", status_code=202, response_model=RegressionAccepted, responses=responses(400, 429)
)
def post_regression(
    body: RegressionRequest,
    session: WriteSession,
    settings: SettingsDep,
    principal: Annotated[Principal, require("regress")],
) -> dict[str, Any]:
    """Re-run the stored fits chosen by the filter (all when empty) with this code."""
    tolerance = check_tolerance(body.tolerance.model_dump(exclude_none=True) if body.tolerance else None)
    selection = body.model_dump(exclude={"tolerance"}, exclude_none=True)
    regression = Regression(selection=selection, tolerance=tolerance)
    session.add(regression)
    session.flush()
    job, _ = REGRESSION.enqueue(
        session,
        RegressionJob(regression_id=regression.id),
        max_attempts=settings.max_attempts,
        owner_token_id=principal.token_id,
    )
    regression.job_id = job.id
    audit(principal, "regression.request", regression=regression.id)
    return {"job_id": job.id, "regression_id": regression.id}


@router.get("/regressions/{regression_id}", response_model=RegressionOut, responses=responses(404))
def get_regression(
    regression_id: Annotated[int, Path(ge=1, le=MAX_ID)],
    session: ReadSession,
    principal: Annotated[Principal, require("read")],
) -> dict[str, Any]:
    regression = session.get(Regression, regression_id)
    if regression is None:
        raise NotFound(f"no regression {regression_id}")
    job = session.get(Job, regression.job_id) if regression.job_id else None
    return {
        "regression_id": regression.id,
        "job_id": regression.job_id,
        "state": job.state.value if job else "failed",
        "passed": regression.passed,
        "selection": regression.selection,
        "tolerance": regression.tolerance,
        "results": regression.results,
        "error": job.error if job else None,
    }
