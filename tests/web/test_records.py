"""The visit-aware report and the record pages in-process, on real processed trials: the report
shows the latest visit's clinical summary (both sides, normal band, out-of-band), overlays a second
visit with the differences tabulated (checked against the documents' own numbers), and subjects,
visits and trials are created, corrected, moved and deleted on the pages — audited like the API."""

from __future__ import annotations

import datetime as dt
import logging
import re

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from gaitlab.app.db.models import Deletion, Subject, Trial, Visit
from gaitlab.pipeline.clinical.curves import pool_clinical
from tests.conftest import real_trial_path
from tests.web import seed


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    app = seed.make_app(tmp_path_factory.mktemp("records-data"))
    seed.ensure_schema(app)
    secrets = seed.tokens(app)
    pre, post = seed.processed("walk.c3d"), seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")
    seed.add_subject(app, "V01", 1.76, 74.0, [pre, post])
    with app.state.db.write() as session:
        subject = session.scalar(select(Subject).where(Subject.code == "V01"))
        trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)))
        for trial, (day, label) in zip(
            trials, ((dt.date(2026, 1, 10), "pre-op"), (dt.date(2026, 6, 10), "post-op")), strict=True
        ):
            visit = Visit(subject_id=subject.id, visit_date=day, label=label, notes=f"{label} notes")
            session.add(visit)
            session.flush()
            trial.visit_id = visit.id
    return app, secrets, pre, post


def client(served, role: str) -> TestClient:
    app, secrets = served[0], served[1]
    c = TestClient(app, follow_redirects=False)
    assert c.post("/web/sign-in", data={"token": secrets[role]}).status_code == 303
    return c


def visit_ids(served) -> dict[str, int]:
    with served[0].state.db.read() as session:
        return {v.label: v.id for v in session.scalars(select(Visit))}


def test_the_report_leads_with_the_latest_visits_clinical_summary(served):
    page = client(served, "clinician").get("/web/subjects/V01").text
    assert "Clinical summary: 2026-06-10 · post-op" in page and "post-op notes" in page
    assert page.index('id="clinical-summary"') < page.index('id="detail"')  # summary first, detail below
    assert re.search(r'<details class="detail" id="detail">\s*<summary>Model-fit detail', page)
    lines = re.findall(r'<li data-joint="(\w+)">([^<]+)</li>', page)
    assert lines and all("% of the cycle outside the band" in text for _, text in lines)
    knee = re.search(r'<figure class="chart" id="clinical-knee-flexion-deg">.*?</figure>', page, re.S).group(
        0
    )
    assert 'class="curve left"' in knee and 'class="curve right"' in knee and "normal-band" in knee
    clinical = pool_clinical([served[3]])
    cadence = clinical.sides["left"].spatio_temporal["cadence_steps_min"].mean
    row = re.search(r'<tr data-name="cadence_steps_min">(.*?)</tr>', page, re.S).group(1)
    assert f"{cadence:.2f}" in row
    assert re.search(r'<tr data-channel="knee_flexion_deg"><th>Knee flexion</th>', page)  # out-of-band table
    for developer_text in ("POST /", "over the API", "../shared"):
        assert developer_text not in page


def test_two_visits_overlaid_with_their_differences(served):
    ids = visit_ids(served)
    page = (
        client(served, "clinician")
        .get(f"/web/subjects/V01?visit={ids['post-op']}&compare={ids['pre-op']}")
        .text
    )
    assert "2026-01-10 · pre-op against 2026-06-10 · post-op" in page
    first, second = pool_clinical([served[2]]), pool_clinical([served[3]])
    a = np.array(first.sides["right"].curves["knee_flexion_deg"].mean, float)
    b = np.array(second.sides["right"].curves["knee_flexion_deg"].mean, float)
    row = re.search(
        r'<tr data-channel="knee_flexion_deg">(.*?)</tr>', page.split('id="differences"')[1], re.S
    ).group(1)
    cells = re.findall(r'<td class="num">([^<]+)</td>', row)
    assert cells[2] == f"{np.nanmean(b - a):+.2f}"  # right side, mean difference
    chart = re.search(
        r'<figure class="chart" id="compare-right-knee-flexion-deg">.*?</figure>', page, re.S
    ).group(0)
    assert 'class="curve right"' in chart and 'class="curve right second"' in chart


def test_records_pages_create_edit_move_delete_and_audit(served, caplog):
    admin = client(served, "admin")
    with caplog.at_level(logging.INFO, logger="gaitlab.audit"):
        made = admin.post("/web/subjects", data={"code": "N01", "height_m": "1,70", "mass_kg": "65"})
        assert made.status_code == 303 and made.headers["location"].startswith("/web/subjects/N01/records")
        assert (
            admin.post("/web/subjects", data={"code": "N01", "height_m": "1.7", "mass_kg": "65"}).status_code
            == 409
        )
        assert (
            admin.post("/web/subjects", data={"code": "N02", "height_m": "9", "mass_kg": "65"}).status_code
            == 400
        )
        assert (
            admin.post(
                "/web/subjects/N01/edit", data={"code": "N01", "height_m": "1.72", "mass_kg": "66"}
            ).status_code
            == 303
        )
        assert (
            admin.post(
                "/web/subjects/N01/visits",
                data={"date": "2026-03-01", "label": "pre-op", "notes": "before SEMLS"},
            ).status_code
            == 303
        )
        with served[0].state.db.read() as session:
            subject = session.scalar(select(Subject).where(Subject.code == "N01"))
            visit = session.scalar(select(Visit).where(Visit.subject_id == subject.id))
            assert subject.height_m == 1.72 and visit.notes == "before SEMLS"
        data = real_trial_path("PiG_Calibration3_FF.c3d").read_bytes()
        up = admin.post(
            "/web/subjects/N01/trials",
            data={"kind": "walk", "visit_id": str(visit.id)},
            files={"file": ("static.c3d", data, "application/octet-stream")},
        )
        assert up.status_code == 303, up.text
        trial_id = int(up.headers["location"].rsplit("=", 1)[1])
        records = admin.get("/web/subjects/N01/records").text
        assert f'data-trial="{trial_id}"' in records and "static.c3d" in records
        assert (
            admin.post(
                f"/web/trials/{trial_id}/edit", data={"kind": "static", "visit_id": str(visit.id)}
            ).status_code
            == 303
        )
        assert admin.get(f"/web/subjects/N01/visits/{visit.id}/delete").status_code == 409  # has a trial
        gone = admin.post(f"/web/subjects/N01/visits/{visit.id}/delete", data={"confirm": str(visit.id)})
        assert gone.status_code == 409
        # a POST without the confirmation page's field deletes nothing: it is sent to that page
        unconfirmed = admin.post(f"/web/trials/{trial_id}/delete")
        assert (
            unconfirmed.status_code == 303
            and unconfirmed.headers["location"] == f"/web/trials/{trial_id}/delete"
        )
        assert f'data-trial="{trial_id}"' in admin.get("/web/subjects/N01/records").text
        confirm = admin.get(f"/web/trials/{trial_id}/delete").text
        assert "static.c3d" in confirm and f'name="confirm" value="{trial_id}"' in confirm
        assert (
            admin.post(f"/web/trials/{trial_id}/delete", data={"confirm": "1" + str(trial_id)}).status_code
            == 400
        )
        assert (
            admin.post(f"/web/trials/{trial_id}/delete", data={"confirm": str(trial_id)}).status_code == 303
        )
        key = re.search(r'name="key" value="([^"]*)"', admin.get("/web/subjects/N01/delete").text).group(1)
        assert (
            admin.post("/web/subjects/N01/delete", data={"confirm": "wrong", "key": key}).status_code == 400
        )
        assert admin.post("/web/subjects/N01/delete", data={"confirm": "N01", "key": key}).status_code == 303
    actions = [m for m in (r.getMessage() for r in caplog.records) if "via=web" in m]
    for action in (
        "subject.create",
        "subject.edit",
        "visit.create",
        "trial.upload",
        "trial.edit",
        "trial.delete",
        "subject.delete",
    ):
        assert any(f"action={action}" in m for m in actions), action
    with served[0].state.db.read() as session:
        trail = [(d.kind, d.subject_code) for d in session.scalars(select(Deletion).order_by(Deletion.id))]
        assert trail[-2:] == [("trial", "N01"), ("subject", "N01")]


def test_deletes_ask_first_naming_what_goes(served):
    """Each Delete on the records page is a link to a confirmation page (no JavaScript) listing the
    trials and files that go, with Cancel and Delete; a subject's page sends back the records it
    listed, so one added after it was shown makes the delete refuse (409) rather than take it."""
    app = served[0]
    admin = client(served, "admin")
    assert (
        admin.post("/web/subjects", data={"code": "D01", "height_m": "1.7", "mass_kg": "60"}).status_code
        == 303
    )
    assert (
        admin.post("/web/subjects/D01/visits", data={"date": "2026-02-01", "label": "a"}).status_code == 303
    )
    assert (
        admin.post("/web/subjects/D01/visits", data={"date": "2026-02-02", "label": "empty"}).status_code
        == 303
    )
    with app.state.db.read() as session:
        subject_id = session.scalar(select(Subject.id).where(Subject.code == "D01"))
        ids = {v.label: v.id for v in session.scalars(select(Visit).where(Visit.subject_id == subject_id))}
    for name in ("walk.c3d", "PiG_Calibration3_FF.c3d"):
        up = admin.post(
            "/web/subjects/D01/trials",
            data={"kind": "walk", "visit_id": str(ids["a"])},
            files={"file": (name, real_trial_path(name).read_bytes(), "application/octet-stream")},
        )
        assert up.status_code == 303, up.text
    records = admin.get("/web/subjects/D01/records").text
    assert "<form" not in records.split('id="delete-subject"')[1]  # the delete is a link to its page
    links = re.findall(r'<a class="button-link danger" href="([^"]+)"', records)
    assert "/web/subjects/D01/delete" in links and f"/web/subjects/D01/visits/{ids['empty']}/delete" in links
    page = admin.get("/web/subjects/D01/delete")
    assert page.status_code == 200
    text = page.text
    assert "2 trial(s)" in text and "2 visit(s)" in text and "0 fit(s)" in text
    with app.state.db.read() as session:
        trials = list(session.scalars(select(Trial).where(Trial.subject_id == subject_id)))
    assert len(trials) == 2
    for trial in trials:
        assert f'data-trial="{trial.id}"' in text and trial.file_name in text and trial.sha256[:12] in text
    assert 'href="/web/subjects/D01/records" id="delete-cancel">Cancel</a>' in text
    assert re.search(r'<form method="post" action="/web/subjects/D01/delete"', text)
    key = re.search(r'name="key" value="([^"]*)"', text).group(1)
    # a visit deleted after the page was shown: the key no longer matches, nothing is deleted
    visit = admin.get(f"/web/subjects/D01/visits/{ids['empty']}/delete").text
    assert "the empty visit 2026-02-02 · empty" in visit
    assert (
        admin.post(
            f"/web/subjects/D01/visits/{ids['empty']}/delete", data={"confirm": str(ids["empty"])}
        ).status_code
        == 303
    )
    stale = admin.post("/web/subjects/D01/delete", data={"confirm": "D01", "key": key})
    assert stale.status_code == 409 and "changed since the confirmation page" in stale.text
    assert admin.get("/web/subjects/D01/records").status_code == 200  # still there
    fresh = re.search(r'name="key" value="([^"]*)"', admin.get("/web/subjects/D01/delete").text).group(1)
    done = admin.post("/web/subjects/D01/delete", data={"confirm": "D01", "key": fresh})
    assert done.status_code == 303 and "2 trials" in done.headers["location"].replace("%20", " ")
    assert admin.get("/web/subjects/D01/records").status_code == 404
    uploader = client(served, "uploader")
    for path in ("/web/subjects/V01/delete", "/web/trials/1/delete"):
        assert uploader.get(path).status_code == 403, path


def test_sign_in_is_audited_and_roles_hold_on_the_record_pages(served, caplog):
    with caplog.at_level(logging.INFO, logger="gaitlab.audit"):
        clinician = client(served, "clinician")
    assert any("action=web.sign_in" in r.getMessage() for r in caplog.records)
    assert clinician.get("/web/subjects/V01/records").status_code == 403
    assert (
        clinician.post("/web/subjects", data={"code": "X", "height_m": "1.7", "mass_kg": "60"}).status_code
        == 403
    )
    uploader = client(served, "uploader")
    page = uploader.get("/web/subjects/V01/records").text
    assert "Delete" not in page and "Save the visit" in page
    assert uploader.post("/web/subjects/V01/delete", data={"confirm": "V01"}).status_code == 403
    assert uploader.post("/web/trials/1/delete").status_code == 403


def test_the_export_buttons_download_with_the_session_cookie(served):
    ids = visit_ids(served)
    c = client(served, "clinician")
    page = c.get(f"/web/subjects/V01?visit={ids['post-op']}").text
    links = re.findall(r'href="(/web/[^"]+/export[^"]*)"', page)
    assert any("format=pdf" in link for link in links) and any("format=c3d" in link for link in links)
    pdf = c.get(
        f"/web/subjects/V01/visits/{ids['post-op']}/export",
        params={"format": "pdf", "normal": "winter-biomac"},
    )
    assert (
        pdf.status_code == 200
        and pdf.headers["content-type"] == "application/pdf"
        and pdf.content[:5] == b"%PDF-"
    )
    assert 'attachment; filename="' in pdf.headers["content-disposition"]
    csv = c.get(f"/web/subjects/V01/visits/{ids['post-op']}/export", params={"format": "csv"})
    assert csv.status_code == 200 and csv.text.count("\n") > 100  # one row per % cycle, both sides
    assert (
        c.get(f"/web/subjects/V01/visits/{ids['post-op']}/export", params={"format": "exe"}).status_code
        == 400
    )
    assert c.get("/web/subjects/V01/visits/999999/export").status_code == 404
    signed_out = TestClient(served[0], follow_redirects=False)
    assert signed_out.get(f"/web/subjects/V01/visits/{ids['post-op']}/export").status_code == 303
