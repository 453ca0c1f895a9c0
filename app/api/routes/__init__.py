"""One router per resource; `ROUTERS` is the order they are included in."""

from gaitlab.app.api.routes import exports, fits, health, jobs, regressions, reports, subjects, trials, visits

ROUTERS = (
    health.router,
    subjects.router,
    visits.router,
    trials.router,
    jobs.router,
    fits.router,
    reports.router,
    regressions.router,
    exports.router,
)
