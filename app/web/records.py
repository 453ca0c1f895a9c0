"""The pages that change records: subjects, visits and trials (create, edit, delete) and uploads.

    GET  /web/subjects/new, POST /web/subjects                     a new subject (upload role)
    GET  /web/subjects/{code}/records (also /upload)               the subject's visits and trials,
                                                                   with the forms below
    POST /web/subjects/{code}/edit | /delete                       correct it | delete it (admin)
    POST /web/subjects/{code}/visits, /visits/{id}/edit | /delete  a visit: new | edit | delete (admin)
    POST /web/subjects/{code}/trials                               upload a trial into a visit
    POST /web/trials/{id}/edit | /delete                           move/re-kind | delete (admin)
    GET  the three /delete paths                                   the delete's confirmation page

Every change goes through the same service functions as the API (`gaitlab.app.services`) and is
written to the audit log like the API's, with `via=web`. Deletes keep their trail (`deletions`).
A delete is two steps, neither needing JavaScript: the records page's Delete links open a
confirmation page (GET, changes nothing) naming exactly what goes (the trials and their files,
fits, visits) with Cancel and Delete; its form POSTs (same-origin, like every page POST) a
`confirm` field: the subject's code typed in, or the trial's / visit's id, and for a subject the
`deletion_key` of what was shown, so records added since are never deleted unseen (409). A POST
without `confirm` (an old page, a script) is sent to the confirmation page (303), deleting nothing.
"""

from __future__ import annotations

import datetime as dt
from typing import Any
from urllib.parse import quote

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from pydantic import ValidationError
from starlette.datastructures import FormData, UploadFile

from gaitlab.app.api.schemas import SubjectIn, SubjectPatch
from gaitlab.app.core.errors import BadRequest, status_of
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.services import visits
from gaitlab.app.services.subjects import create_subject, get_subject, update_subject
from gaitlab.app.services.trials import get_trial
from gaitlab.app.web import data
from gaitlab.app.web.access import Admin, PageRoute, PostingAdmin, PostingUploader, Uploader, render
from gaitlab.pipeline.errors import GaitlabError

router = APIRouter(prefix="/web", include_in_schema=False, route_class=PageRoute)


def _records_url(code: str, message: str = "") -> str:
    return f"/web/subjects/{quote(code, safe='')}/records" + (f"?done={quote(message)}" if message else "")


def _refused(request: Request, principal: Principal, error: GaitlabError, title: str) -> HTMLResponse:
    return render(
        request,
        "error.html",
        {"principal": principal, "title": title, "detail": str(error)},
        status_of(error),
    )


def _validation_text(error: ValidationError) -> str:
    first = error.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "form"
    return f"{where}: {first['msg']}"


def _floats(form: FormData, *names: str) -> dict[str, Any]:
    out = {}
    for name in names:
        raw = str(form.get(name) or "").strip().replace(",", ".")
        if raw:
            try:
                out[name] = float(raw)
            except ValueError:
                raise BadRequest(f"{name}: {raw!r} is not a number") from None
    return out


def _visit_fields(form: FormData) -> visits.VisitFields:
    raw = str(form.get("date") or "").strip()
    try:
        day = dt.date.fromisoformat(raw) if raw else None
    except ValueError:
        raise BadRequest(f"the date {raw!r} is not a date (YYYY-MM-DD)") from None
    return visits.VisitFields(day, str(form.get("label") or ""), str(form.get("notes") or ""))


def _confirm_page(request: Request, principal: Principal, context: dict[str, Any]) -> Response:
    return render(request, "delete_confirm.html", {"principal": principal, **context})


def _unconfirmed(form: FormData, expected: str, url: str) -> Response | None:
    """None when the form confirms (its `confirm` is `expected`); else the answer: to the
    confirmation page (no `confirm` at all), or a refusal (a wrong one)."""
    given = form.get("confirm")
    if given is None:
        return RedirectResponse(url, status_code=303)
    if str(given).strip() != expected:
        raise BadRequest(
            f"the confirmation {str(given)[:40]!r} does not name this record; nothing was deleted"
        )
    return None


# ------------------------------------------------------------------ subjects


@router.get("/subjects/new", response_class=HTMLResponse)
def new_subject_form(request: Request, principal: Uploader) -> Response:
    return render(request, "subject_new.html", {"principal": principal})


@router.post("/subjects", response_class=HTMLResponse)
async def new_subject(request: Request, principal: PostingUploader) -> Response:
    form = await request.form()
    try:
        body = SubjectIn(id=str(form.get("code") or "").strip(), **_floats(form, "height_m", "mass_kg"))
        with request.app.state.db.write() as session:
            subject = create_subject(session, body.model_dump(mode="json", by_alias=True, exclude_none=True))
            code = subject.code
    except ValidationError as error:
        return _refused(request, principal, BadRequest(_validation_text(error)), "Subject not created")
    except GaitlabError as error:
        return _refused(request, principal, error, "Subject not created")
    audit(principal, "subject.create", via="web", subject=code)
    return RedirectResponse(_records_url(code, f"Subject {code} created."), status_code=303)


@router.get("/subjects/{code}/records", response_class=HTMLResponse)
@router.get("/subjects/{code}/upload", response_class=HTMLResponse)
def records_page(
    request: Request, code: str, principal: Uploader, done: str = "", uploaded: int | None = None
) -> Response:
    """The subject's visits and trials with the forms that change them (upload role)."""
    with request.app.state.db.read() as session:
        context = data.records_context(session, code)
    if context is None:
        return render(
            request,
            "error.html",
            {
                "principal": principal,
                "title": "No such subject",
                "detail": f"There is no subject with the code {code!r}.",
            },
            404,
        )
    message = done[:200] or (
        f"Trial {uploaded} received; it is processed in the background." if uploaded else None
    )
    return render(request, "records.html", {"principal": principal, "message": message, **context})


@router.post("/subjects/{code}/edit", response_class=HTMLResponse)
async def edit_subject(request: Request, code: str, principal: PostingUploader) -> Response:
    form = await request.form()
    try:
        new_code = str(form.get("code") or "").strip()
        changes = SubjectPatch(
            **({"id": new_code} if new_code else {}), **_floats(form, "height_m", "mass_kg")
        ).model_dump(exclude_unset=True)
        with request.app.state.db.write() as session:
            subject = update_subject(session, get_subject(session, code), changes)
            code_now = subject.code
    except ValidationError as error:
        return _refused(request, principal, BadRequest(_validation_text(error)), "Subject not changed")
    except GaitlabError as error:
        return _refused(request, principal, error, "Subject not changed")
    audit(
        principal,
        "subject.edit",
        via="web",
        subject=code_now,
        was=code,
        fields=",".join(sorted(changes)) or "-",
    )
    return RedirectResponse(_records_url(code_now, "Subject saved."), status_code=303)


def _subject_delete_url(code: str) -> str:
    return f"/web/subjects/{quote(code, safe='')}/delete"


@router.get("/subjects/{code}/delete", response_class=HTMLResponse)
def confirm_delete_subject(request: Request, code: str, principal: Admin) -> Response:
    try:
        with request.app.state.db.read() as session:
            detail = visits.subject_deletion(session, get_subject(session, code))
    except GaitlabError as error:
        return _refused(request, principal, error, "Subject not found")
    return _confirm_page(
        request,
        principal,
        {
            "title": f"Delete subject {code}?",
            "action": _subject_delete_url(code),
            "cancel": _records_url(code),
            "hidden": {"key": visits.deletion_key(detail)},
            "typed_code": code,
            "trials": detail["trials"],
            "counts": [
                f"{len(detail['trials'])} trial(s) and their processed results",
                f"{len(detail['visits'])} visit(s)",
                f"{len(detail['fit_ids'])} fit(s) and their stored reports",
            ],
            "button": f"Delete subject {code}",
        },
    )


@router.post("/subjects/{code}/delete", response_class=HTMLResponse)
async def delete_subject(request: Request, code: str, principal: PostingAdmin) -> Response:
    form = await request.form()
    if form.get("confirm") is None:
        return RedirectResponse(_subject_delete_url(code), status_code=303)
    if str(form.get("confirm") or "").strip() != code:
        return _refused(
            request,
            principal,
            BadRequest(f"type the subject code {code!r} into the confirmation box to delete it"),
            "Subject not deleted",
        )
    key = str(form.get("key") or "") or None
    try:
        with request.app.state.db.write() as session:
            detail = visits.delete_subject(session, principal, code, via="web", expected_key=key)
    except GaitlabError as error:
        return _refused(request, principal, error, "Subject not deleted")
    message = f"Subject {code} deleted ({len(detail['trials'])} trials, {len(detail['fit_ids'])} fits); the trail is kept."
    return RedirectResponse(f"/web/subjects?done={quote(message)}", status_code=303)


# ------------------------------------------------------------------ visits


@router.post("/subjects/{code}/visits", response_class=HTMLResponse)
async def new_visit(request: Request, code: str, principal: PostingUploader) -> Response:
    form = await request.form()
    try:
        with request.app.state.db.write() as session:
            visit = visits.create_visit(session, get_subject(session, code), _visit_fields(form))
            visit_id = visit.id
    except GaitlabError as error:
        return _refused(request, principal, error, "Visit not created")
    audit(principal, "visit.create", via="web", subject=code, visit=visit_id)
    return RedirectResponse(_records_url(code, "Visit added."), status_code=303)


@router.post("/subjects/{code}/visits/{visit_id}/edit", response_class=HTMLResponse)
async def edit_visit(request: Request, code: str, visit_id: int, principal: PostingUploader) -> Response:
    form = await request.form()
    try:
        with request.app.state.db.write() as session:
            subject = get_subject(session, code)
            visits.update_visit(session, visits.get_visit(session, subject, visit_id), _visit_fields(form))
    except GaitlabError as error:
        return _refused(request, principal, error, "Visit not changed")
    audit(principal, "visit.edit", via="web", subject=code, visit=visit_id)
    return RedirectResponse(_records_url(code, "Visit saved."), status_code=303)


def _visit_delete_url(code: str, visit_id: int) -> str:
    return f"/web/subjects/{quote(code, safe='')}/visits/{visit_id}/delete"


@router.get("/subjects/{code}/visits/{visit_id}/delete", response_class=HTMLResponse)
def confirm_delete_visit(request: Request, code: str, visit_id: int, principal: Admin) -> Response:
    try:
        with request.app.state.db.read() as session:
            visit = visits.get_visit(session, get_subject(session, code), visit_id)
            visits.check_visit_empty(session, visit)
            name = visits.visit_name(visit)
    except GaitlabError as error:
        return _refused(request, principal, error, "Visit not deleted")
    return _confirm_page(
        request,
        principal,
        {
            "title": f"Delete the visit {name} of {code}?",
            "action": _visit_delete_url(code, visit_id),
            "cancel": _records_url(code),
            "hidden": {"confirm": str(visit_id)},
            "trials": [],
            "counts": [f"the empty visit {name} (no trials)"],
            "button": "Delete the visit",
        },
    )


@router.post("/subjects/{code}/visits/{visit_id}/delete", response_class=HTMLResponse)
async def delete_visit(request: Request, code: str, visit_id: int, principal: PostingAdmin) -> Response:
    form = await request.form()
    try:
        answer = _unconfirmed(form, str(visit_id), _visit_delete_url(code, visit_id))
        if answer is not None:
            return answer
        with request.app.state.db.write() as session:
            subject = get_subject(session, code)
            visits.delete_visit(
                session, principal, subject, visits.get_visit(session, subject, visit_id), via="web"
            )
    except GaitlabError as error:
        return _refused(request, principal, error, "Visit not deleted")
    return RedirectResponse(_records_url(code, "Visit deleted."), status_code=303)


# ------------------------------------------------------------------ trials


@router.post("/subjects/{code}/trials", response_class=HTMLResponse)
async def upload_trial(request: Request, code: str, principal: PostingUploader) -> Response:
    form = await request.form()
    upload, kind = form.get("file"), str(form.get("kind") or "walk")
    visit_id = data.int_or_none(form.get("visit_id"))
    try:
        trial_id, visit_id = await run_in_threadpool(
            data.store_upload, request.app, code, upload, kind, visit_id, principal.token_id
        )
    except GaitlabError as error:
        return _refused(request, principal, error, "Upload refused")
    finally:
        if isinstance(upload, UploadFile):
            await upload.close()
    audit(principal, "trial.upload", via="web", subject=code, trial=trial_id, visit=visit_id)
    return RedirectResponse(
        f"/web/subjects/{quote(code, safe='')}/records?uploaded={trial_id}", status_code=303
    )


@router.post("/trials/{trial_id}/edit", response_class=HTMLResponse)
async def edit_trial(request: Request, trial_id: int, principal: PostingUploader) -> Response:
    form = await request.form()
    kind = str(form.get("kind") or "") or None
    visit_id, target = data.int_or_none(form.get("visit_id")), str(form.get("subject") or "").strip()
    try:
        with request.app.state.db.write() as session:
            trial = get_trial(session, trial_id)
            other = get_subject(session, target) if target else None
            visits.edit_trial(session, trial, kind=kind, visit_id=None if other else visit_id, subject=other)
            code = data.subject_code(session, trial.subject_id)
    except GaitlabError as error:
        return _refused(request, principal, error, "Trial not changed")
    audit(principal, "trial.edit", via="web", trial=trial_id, subject=code, visit=visit_id, kind=kind)
    return RedirectResponse(_records_url(code, f"Trial {trial_id} saved."), status_code=303)


@router.get("/trials/{trial_id}/delete", response_class=HTMLResponse)
def confirm_delete_trial(request: Request, trial_id: int, principal: Admin) -> Response:
    try:
        with request.app.state.db.read() as session:
            trial = get_trial(session, trial_id)
            code = data.subject_code(session, trial.subject_id)
            record = visits.trial_record(trial)
    except GaitlabError as error:
        return _refused(request, principal, error, "Trial not found")
    return _confirm_page(
        request,
        principal,
        {
            "title": f"Delete trial {trial_id} of {code}?",
            "action": f"/web/trials/{trial_id}/delete",
            "cancel": _records_url(code),
            "hidden": {"confirm": str(trial_id)},
            "trials": [record],
            "counts": [f"trial {trial_id} ({record['file_name']}) and its processed result"],
            "button": f"Delete trial {trial_id}",
        },
    )


@router.post("/trials/{trial_id}/delete", response_class=HTMLResponse)
async def delete_trial(request: Request, trial_id: int, principal: PostingAdmin) -> Response:
    form = await request.form()
    try:
        answer = _unconfirmed(form, str(trial_id), f"/web/trials/{trial_id}/delete")
        if answer is not None:
            return answer
        with request.app.state.db.write() as session:
            trial = get_trial(session, trial_id)
            code = data.subject_code(session, trial.subject_id)
            visits.delete_trial(session, principal, trial, via="web")
    except GaitlabError as error:
        return _refused(request, principal, error, "Trial not deleted")
    return RedirectResponse(
        _records_url(code, f"Trial {trial_id} deleted; its file's hash is kept in the trail."),
        status_code=303,
    )
