"""The clinician's HTML pages (issue 6): sign-in, subjects, visits, subject and cohort reports, job
progress; and the front door `/` with the API's docs served from the package (`api_docs`).

`router` is the APIRouter the service includes (the pages under /web, plus /, /docs, /redoc). See
gaitlab.app.web.pages for the routes, gaitlab.app.web.charts for the server-side SVG charts and
docs/web.md for the user's guide.
"""

from fastapi import APIRouter

from gaitlab.app.web import api_docs, downloads, pages, records
from gaitlab.app.web.pages import cohort_report_page, subject_report_page

router = APIRouter()
router.include_router(records.router)  # before pages: /subjects/new is not a subject code
router.include_router(pages.router)
router.include_router(downloads.router)
router.include_router(api_docs.router)

__all__ = ["cohort_report_page", "router", "subject_report_page"]
