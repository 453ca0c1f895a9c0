"""The FastAPI application factory.

    create_app(settings=None) -> FastAPI     settings default to the environment's
    app_from_env() -> FastAPI                for `uvicorn --factory gaitlab.app.api.main:app_from_env`
    served_app()                             the app as `gaitlab serve` runs it: with the body
                                             timeout for slow clients (its uvicorn factory)

The app holds one `Database` (app.state.db) and the settings (app.state.settings). It includes
`gaitlab.app.web.router` (the clinician pages, and /, /docs, /redoc).
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from gaitlab.app import web
from gaitlab.app.api import problems
from gaitlab.app.api.middleware import BodyLimit, SecurityHeaders
from gaitlab.app.api.routes import ROUTERS
from gaitlab.app.api.slow_clients import BODY_TIMEOUT_S, BodyTimeout
from gaitlab.app.core.cache import LruCache
from gaitlab.app.core.config import Settings, load_settings, prepare_data_dir
from gaitlab.app.core.version import code_version
from gaitlab.app.db.engine import Database

log = logging.getLogger("gaitlab.api")


class GaitlabApi(FastAPI):
    """FastAPI whose OpenAPI document also names the Problem schema every error answer has."""

    def openapi(self) -> dict[str, Any]:
        if self.openapi_schema:
            return self.openapi_schema
        schema = get_openapi(
            title=self.title, version=self.version, description=self.description, routes=self.routes
        )
        schema.setdefault("components", {}).setdefault("schemas", {})["Problem"] = (
            problems.Problem.model_json_schema()
        )
        self.openapi_schema = schema
        return schema


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or load_settings()
    prepare_data_dir(settings)
    app = GaitlabApi(
        title="gaitlab",
        version=code_version(),
        docs_url=None,
        redoc_url=None,  # app/web/api_docs.py
        description="Processing service for clinical gait labs: trials, fits, reports. "
        "Every route but /health needs `Authorization: Bearer <token>`.",
    )
    app.state.settings = settings
    app.state.db = Database(settings.url)
    app.state.principals = LruCache(1024, ttl_s=settings.token_cache_s)  # gaitlab.app.api.deps
    app.state.subject_reports = LruCache(256)  # gaitlab.app.services.reports.subject_report_json
    app.state.fresh_reports = LruCache(256)  # ... and the change stamp it was read at (routes/reports.py)
    app.state.subject_pages = LruCache(32)  # the report pages' bytes (gaitlab.app.web.pages)
    problems.install(app)
    for router in ROUTERS:
        app.include_router(router)
    app.include_router(web.router)
    # multipart framing on top of the file itself: allow 1 MiB of slack before the body limit
    app.add_middleware(
        BodyLimit, upload_bytes=settings.max_upload_bytes + (1 << 20), json_bytes=settings.max_json_bytes
    )
    app.add_middleware(SecurityHeaders)
    return app


def app_from_env() -> FastAPI:
    return create_app(load_settings())


def served_app() -> BodyTimeout:
    return BodyTimeout(app_from_env(), BODY_TIMEOUT_S)
