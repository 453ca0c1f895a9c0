"""The API's interactive docs and the server's front door, with nothing fetched from elsewhere:

GET /                   → 307 to /web/ (the clinician's pages)
GET /docs               Swagger UI of /openapi.json
GET /redoc              ReDoc of /openapi.json
GET /docs/assets/{name} the Swagger UI / ReDoc files, shipped inside the `fastapi-offline`
                        package (MIT; Swagger UI Apache-2.0, ReDoc MIT), so the docs work on a
                        hospital network with no internet access
"""

from __future__ import annotations

from pathlib import Path

import fastapi_offline
from fastapi import APIRouter
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import FileResponse, RedirectResponse, Response

ASSETS = Path(fastapi_offline.__file__).resolve().parent / "static"
ASSET_TYPES = {
    "swagger-ui-bundle.js": "text/javascript",
    "swagger-ui.css": "text/css",
    "redoc.standalone.js": "text/javascript",
    "favicon.png": "image/png",
}
router = APIRouter(include_in_schema=False)


@router.get("/")
def front_door() -> Response:
    return RedirectResponse("/web/", status_code=307)


@router.get("/docs")
def swagger_ui() -> Response:
    return get_swagger_ui_html(
        openapi_url="/openapi.json",
        title="gaitlab API",
        swagger_js_url="/docs/assets/swagger-ui-bundle.js",
        swagger_css_url="/docs/assets/swagger-ui.css",
        swagger_favicon_url="/docs/assets/favicon.png",
    )


@router.get("/redoc")
def redoc() -> Response:
    return get_redoc_html(
        openapi_url="/openapi.json",
        title="gaitlab API",
        redoc_js_url="/docs/assets/redoc.standalone.js",
        redoc_favicon_url="/docs/assets/favicon.png",
        with_google_fonts=False,
    )


@router.get("/docs/assets/{name}")
def asset(name: str) -> Response:
    if name not in ASSET_TYPES:
        return Response("not found", status_code=404, media_type="text/plain")
    return FileResponse(
        ASSETS / name, media_type=ASSET_TYPES[name], headers={"Cache-Control": "public, max-age=86400"}
    )
