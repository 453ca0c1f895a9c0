"""The clinician's HTML pages (issue 6): sign-in, subjects, subject and cohort reports, job progress.

`router` is the APIRouter the service includes (all paths under /web). See gaitlab.app.web.pages for the
routes, gaitlab.app.web.charts for the server-side SVG charts and docs/web.md for the user's guide.
"""
from gaitlab.app.web.pages import cohort_report_page, router, subject_report_page

__all__ = ["router", "subject_report_page", "cohort_report_page"]
