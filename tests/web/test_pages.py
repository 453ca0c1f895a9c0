"""The pages in-process (FastAPI TestClient over the service's app): sign-in and the session cookie,
access control as on the API, the report shows the JSON report's numbers, escaping, list speed."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from gaitlab.app.web import data, pages, session_cookie
from tests.data_paths import shared_path
from tests.web import seed


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    app = seed.make_app(tmp_path_factory.mktemp("web-data"))
    seed.ensure_schema(app)
    secrets = seed.tokens(app)
    pig = seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")
    seed.add_subject(app, "S001", 1.76, 74.0, [pig], seed.fit_like(pig))
    seed.add_subject(app, "S002", 1.70, 65.0, [pig | {"source": {**pig["source"], "sha256": "x" * 64}}])
    seed.add_subject(app, "<b>evil</b>", 1.7, 70.0)
    return app, secrets


def client(served, role: str | None) -> TestClient:
    app, secrets = served
    c = TestClient(app, base_url="http://testserver", follow_redirects=False)
    if role:
        r = c.post("/web/sign-in", data={"token": secrets[role], "next": "/web/subjects"})
        assert r.status_code == 303 and r.headers["location"] == "/web/subjects"
    return c


def test_signed_out_is_sent_to_sign_in(served):
    c = client(served, None)
    for path in ("/web/subjects", "/web/subjects/S001", "/web/cohort", "/web/jobs/1"):
        r = c.get(path)
        assert r.status_code == 303 and r.headers["location"].startswith("/web/sign-in?next=")
    assert c.get("/web/sign-in").status_code == 200


def test_the_cookie_is_signed_httponly_strict_and_holds_no_secret(served):
    app, secrets = served
    c = TestClient(app, follow_redirects=False)
    r = c.post("/web/sign-in", data={"token": secrets["clinician"]})
    cookie = r.headers["set-cookie"]
    assert (
        "HttpOnly" in cookie
        and "SameSite=strict" in cookie.replace("Strict", "strict")
        and "Path=/" in cookie
    )
    assert secrets["clinician"] not in cookie
    value = r.cookies[session_cookie.COOKIE_NAME]
    assert c.get("/web/subjects").status_code == 200
    forged = value[:-3] + ("AAA" if not value.endswith("AAA") else "BBB")
    c.cookies.set(session_cookie.COOKIE_NAME, forged)
    assert c.get("/web/subjects").status_code == 303
    c.cookies.clear()
    c.cookies.set(session_cookie.COOKIE_NAME, value)
    out = c.post("/web/sign-out")
    assert out.status_code == 303 and 'gaitlab_session=""' in out.headers["set-cookie"]


def test_a_wrong_token_is_refused_and_the_next_url_stays_local(served):
    app, secrets = served
    c = TestClient(app, follow_redirects=False)
    r = c.post("/web/sign-in", data={"token": "glt_wrong"})
    assert r.status_code == 401 and "unknown or revoked" in r.text and "set-cookie" not in r.headers
    r = c.post("/web/sign-in", data={"token": secrets["clinician"], "next": "https://evil.example/"})
    assert r.headers["location"] == "/web/subjects"
    r = c.post(
        "/web/sign-in", data={"token": secrets["clinician"]}, headers={"Origin": "https://evil.example"}
    )
    assert r.status_code == 403


def test_a_revoked_token_ends_its_session(served):
    app, _ = served
    from gaitlab.app.core.security import create_token, revoke_token
    from gaitlab.app.db.models import Role

    with app.state.db.write() as session:
        token, secret = create_token(session, Role.clinician, "to revoke")
        token_id = token.id
    c = TestClient(app, follow_redirects=False)
    c.post("/web/sign-in", data={"token": secret})
    assert c.get("/web/subjects").status_code == 200
    with app.state.db.write() as session:
        revoke_token(session, token_id)
    assert c.get("/web/subjects").status_code == 303


def test_clinician_reads_reports_but_cannot_upload(served):
    c = client(served, "clinician")
    page = c.get("/web/subjects/S001")
    assert page.status_code == 200 and 'id="rms-table"' in page.text
    assert 'enctype="multipart/form-data"' not in page.text  # no upload form shown
    r = c.post("/web/subjects/S001/trials", files={"file": ("a.c3d", b"xx")}, data={"kind": "walk"})
    assert r.status_code == 403 and "may not upload" in r.text
    # nor over the API with the same token
    app, secrets = served
    api = TestClient(app).post(
        "/subjects/S001/trials",
        files={"file": ("a.c3d", b"xx")},
        headers={"Authorization": f"Bearer {secrets['clinician']}"},
    )
    assert api.status_code == 403


def test_uploader_may_upload_but_not_read_reports(served):
    c = client(served, "uploader")
    assert c.get("/web/subjects/S001").status_code == 403
    listing = c.get("/web/subjects").text
    assert 'href="/web/subjects/S001/records"' in listing and 'href="/web/subjects/S001"' not in listing
    form = c.get("/web/subjects/S001/upload")
    assert form.status_code == 200 and 'enctype="multipart/form-data"' in form.text
    assert client(served, "clinician").get("/web/subjects/S001/upload").status_code == 403
    r = c.post(
        "/web/subjects/S001/trials", files={"file": ("bad.c3d", b"not a c3d file")}, data={"kind": "walk"}
    )
    assert r.status_code == 422 and "C3D" in r.text  # the service's format check, the API's status


def test_the_report_page_shows_the_json_reports_numbers(served):
    app, secrets = served
    report = (
        TestClient(app)
        .get("/subjects/S001/report", headers={"Authorization": f"Bearer {secrets['clinician']}"})
        .json()
    )
    fit = report["fits"][-1]
    page = client(served, "clinician").get("/web/subjects/S001").text
    summary = re.search(r'id="fit-summary".*?</table>', page, re.S).group(0)
    for key in ("segment_angle_deg", "joint_centre_mm", "grf_percent_bw"):
        assert f"{fit['summary'][key]:.2f}" in summary
    knee = fit["rms"]["joint_centres_mm"]["knee"]
    row = re.search(
        r'<tr data-group="Joint centre positions" data-name="knee" data-axis="y">(.*?)</tr>', page, re.S
    )
    assert [f"{knee[limb]['y']:.2f}" for limb in ("lead_stance", "trail_swing")] == re.findall(
        r'<td class="num">([-\d.]+)</td>', row.group(1)
    )
    hip_disc = fit["discontinuities"]["moments_Nm"]["hip"]
    row = re.search(
        r'<tr data-group="Joint moments" data-name="hip" data-axis="">(.*?)</tr>',
        page.split('id="discontinuity-table"')[1],
        re.S,
    )
    assert re.findall(r'<td class="num">([-\d.]+)</td>', row.group(1))[:4] == [f"{v:.2f}" for v in hip_disc]
    assert report["subject"]["height_m"] == 1.76 and "1.76 m" in page


def test_the_api_hands_text_html_to_the_page(served):
    app, secrets = served
    headers = {"Authorization": f"Bearer {secrets['clinician']}", "Accept": "text/html"}
    r = TestClient(app).get("/subjects/S001/report", headers=headers)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "Gait report: S001" in r.text
    r = TestClient(app).get("/cohort/report", headers=headers)
    assert r.status_code == 200 and 'id="table-6-1"' in r.text


def test_codes_are_escaped_and_search_filters(served):
    c = client(served, "clinician")
    page = c.get("/web/subjects").text
    assert "<b>evil</b>" not in page and "&lt;b&gt;evil&lt;/b&gt;" in page
    found = c.get("/web/subjects", params={"q": "s00"}).text
    assert "S001" in found and "S002" in found and "evil" not in found
    assert "2 subjects" in found
    assert c.get("/web/subjects", params={"q": "%"}).text.count("/web/subjects/") == 0  # LIKE is escaped


def test_unknown_subject_and_static_files(served):
    c = client(served, "clinician")
    assert c.get("/web/subjects/NOPE").status_code == 404
    css = c.get("/web/static/site.css")
    assert css.status_code == 200 and "@media print" in css.text
    assert c.get("/web/static/..%2Fpages.py").status_code == 404
    assert c.get("/web/static/pages.py").status_code == 404


def test_cohort_page_has_the_thesis_tables(served):
    page = client(served, "clinician").get("/web/cohort").text
    for table in ("table-6-1", "table-6-2", "table-6-3", "table-6-5"):
        assert f'id="{table}"' in page
    assert "needs at least 3 subjects" in page


def test_a_list_of_1000_subjects_is_fast(tmp_path):
    """Benchmark-style: prints the server time; asserts only a generous bound (not a timed test)."""
    app = seed.make_app(tmp_path / "many")
    seed.ensure_schema(app)
    secrets = seed.tokens(app)
    from gaitlab.app.db.models import Subject, Trial, TrialState

    with app.state.db.write() as session:
        subjects = [Subject(code=f"S{i:04d}", height_m=1.7, mass_kg=70.0, document={}) for i in range(1000)]
        session.add_all(subjects)
        session.flush()
        session.add_all(
            [
                Trial(
                    subject_id=s.id,
                    sha256=f"{s.id:064d}",
                    kind="walk",
                    file_name="t.c3d",
                    size_bytes=1,
                    file_format="c3d",
                    state=TrialState.processed,
                )
                for s in subjects
            ]
        )
    c = TestClient(app, follow_redirects=False)
    c.post("/web/sign-in", data={"token": secrets["clinician"]})
    c.get("/web/subjects")  # warm the template cache
    timings = []
    for _ in range(5):
        r = c.get("/web/subjects")
        timings.append(float(r.headers["server-timing"].split("dur=")[1]))
    assert r.text.count('href="/web/subjects/S') == 2000 and "1000 subjects" in r.text
    median_ms = sorted(timings)[2]
    print(f"\n1,000-subject list: median server time {median_ms:.1f} ms (of {timings})")
    assert median_ms < 2000


def test_the_pinzone_sets_are_listed_and_selectable(served):
    """Pinzone 2014 (read from ../shared) is offered like Schwartz 2008 and draws its band."""
    shared_path("data", "normative", "Origin - Pinzone2014.xlsx")
    c = client(served, "clinician")
    listing = c.get("/web/normal-sets").text
    assert "Pinzone 2014, children, centre 1" in listing and "CC-BY-SA-4.0" in listing
    page = c.get("/web/subjects/S001", params={"normal": "pinzone2014-centre2"}).text
    assert "Normal band:</b> Pinzone 2014, children, centre 2" in page
    assert 'value="pinzone2014-centre2" selected' in page and "normal-band" in page


def test_an_admin_builds_a_lab_normal_set_and_the_report_offers_it(served):
    admin = client(served, "admin")
    r = admin.post(
        "/web/normal-sets", data={"key": "lab-adults", "title": "Lab adults", "subjects": "S001, S002"}
    )
    assert r.status_code == 303
    listing = admin.get("/web/normal-sets").text
    assert "Lab adults" in listing and "Winter" in listing and "MIT" in listing
    page = client(served, "clinician").get("/web/subjects/S001", params={"normal": "lab:lab-adults"}).text
    assert "Normal band:</b> Lab adults" in page and 'value="lab:lab-adults" selected' in page
    assert admin.post("/web/normal-sets", data={"key": "x", "subjects": "NOPE"}).status_code == 400
    assert (
        client(served, "clinician")
        .post("/web/normal-sets", data={"key": "y", "subjects": "S001"})
        .status_code
        == 403
    )


def test_incomplete_documents_still_give_a_page(served):
    """A trial without a half cycle and a fit document missing most fields: a page, never a 500."""
    app, _ = served
    pig = seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")
    no_cycle = {
        **pig,
        "cycle": None,
        "cycle_error": "no clean plate contact",
        "sagittal": None,
        "normalised": None,
        "source": {**pig["source"], "sha256": "c" * 64},
    }
    seed.add_subject(
        app,
        "BROKEN",
        1.7,
        70.0,
        [no_cycle],
        {
            "schema": "gaitlab.fit.v1",
            "model": "sum",
            "rms": {"segment_angles_deg": {"foot": {}}},
            "predicted": {"time_s": [0.0, 0.1]},
        },
    )
    page = client(served, "clinician").get("/web/subjects/BROKEN")
    assert page.status_code == 200 and "no clean plate contact" in page.text
    assert "No processed walking trial with a half cycle" in page.text and 'id="rms-table"' in page.text
    assert client(served, "clinician").get("/web/cohort").status_code == 200


def test_asking_for_a_fit_needs_the_fit_role_and_stored_files(served):
    uploader, clinician, ci = client(served, "uploader"), client(served, "clinician"), client(served, "ci")
    assert ci.post("/web/subjects/S001/fits", data={"model": "sum"}).status_code == 403  # ci may not fit
    page = clinician.get("/web/subjects/S001").text
    assert 'action="/web/subjects/S001/fits"' in page
    asked = clinician.post("/web/subjects/S001/fits", data={"model": "sum"})  # queued (no worker here)
    assert asked.status_code == 303 and asked.headers["location"].startswith("/web/jobs/")
    progress = clinician.get(asked.headers["location"])
    assert progress.status_code == 200 and "queued" in progress.text and "S001" in progress.text
    again = clinician.post("/web/subjects/S001/fits", data={"model": "sum"})  # idempotent: same job
    assert again.headers["location"] == asked.headers["location"]
    assert uploader.post("/web/subjects/S001/fits", data={"model": "nope"}).status_code == 400


def test_posts_from_another_site_are_refused_even_for_a_role_that_may(served):
    evil = {"Origin": "https://evil.example"}
    admin = client(served, "admin")
    upload = admin.post("/web/subjects/S001/trials", data={"kind": "walk"}, headers=evil)
    assert (
        upload.status_code == 403
        and "upload trials or change records from this server&#39;s own page" in upload.text
    )
    fit = admin.post("/web/subjects/S001/fits", data={"model": "sum"}, headers=evil)
    assert fit.status_code == 403 and "ask for fits from this server&#39;s own page" in fit.text
    normal = admin.post("/web/normal-sets", data={"key": "x", "subjects": "S001"}, headers=evil)
    assert normal.status_code == 403 and "from this server&#39;s own page" in normal.text
    for path in ("/web/subjects/S001/delete", "/web/trials/1/delete", "/web/subjects/S001/visits"):
        assert admin.post(path, data={"confirm": "S001"}, headers=evil).status_code == 403, path
    same_site = admin.post(
        "/web/normal-sets", data={"key": "x", "subjects": "NOPE"}, headers={"Sec-Fetch-Site": "same-origin"}
    )
    assert same_site.status_code == 400  # let through to the form (no such subject)


def test_the_report_shows_the_fits_and_the_trials_warnings(tmp_path):
    """A clinician sees why a fit may be poor (the fit's `warnings`) before its figures, and the
    trial's processing notes (escaped, like every text from a document)."""
    import html

    app = seed.make_app(tmp_path / "warned")
    seed.ensure_schema(app)
    secrets = seed.tokens(app)
    pig = seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")
    note = "the trial's tibia lengths differ between the legs (457 mm lead, 522 mm trailing, 13 %) <b>x</b>"
    seed.add_subject(app, "S-warn", 1.76, 74.0, [pig], seed.fit_like(pig) | {"warnings": [note]})
    c = TestClient(app, follow_redirects=False)
    c.post("/web/sign-in", data={"token": secrets["clinician"]})
    page = c.get("/web/subjects/S-warn").text
    fit_box = re.search(r'id="fit-warnings".*?</div>', page, re.S).group(0)
    assert note in html.unescape(fit_box) and "<b>x</b>" not in page
    assert page.index('id="fit-warnings"') < page.index('id="fit-summary"')
    trial_box = re.search(r'id="trial-warnings".*?</details>', page, re.S).group(0)
    assert pig["warnings"] and f"{len(pig['warnings'])} processing note" in trial_box
    assert all(w in html.unescape(trial_box) for w in pig["warnings"])


def test_the_report_page_is_made_once_until_what_it_shows_changes(served, monkeypatch):
    """Page bytes are cached under the report's stamp, the query and the viewer: the same page
    again is not made again; a new trial, a live fit job, another viewer or a replaced lab normal
    set make it anew."""
    app, secrets = served
    pig = seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")
    seed.add_subject(app, "CACHED", 1.7, 70.0, [pig | {"source": {**pig["source"], "sha256": "d" * 64}}])
    made = []
    monkeypatch.setattr(pages, "printed_minute", lambda: 0)  # no new minute mid-test (a load flake)
    real = data.subject_report_context
    monkeypatch.setattr(data, "subject_report_context", lambda *a: made.append(a[1]) or real(*a))
    clinician, admin = client(served, "clinician"), client(served, "admin")
    first = clinician.get("/web/subjects/CACHED")
    assert first.status_code == 200 and clinician.get("/web/subjects/CACHED").text == first.text
    api = TestClient(app).get(
        "/subjects/CACHED/report",
        headers={"Authorization": f"Bearer {secrets['clinician']}", "Accept": "text/html"},
    )
    assert api.status_code == 200 and made == ["CACHED"]  # the API's text/html: the same cached page

    assert "Gait report: CACHED" in admin.get("/web/subjects/CACHED").text and len(made) == 2  # viewer
    clinician.get("/web/subjects/CACHED", params={"normal": "none"})
    assert len(made) == 3  # the query

    asked = clinician.post("/web/subjects/CACHED/fits", data={"model": "sum"})  # a live fit job
    job = asked.headers["location"].rsplit("/", 1)[1]
    page = clinician.get("/web/subjects/CACHED").text
    assert len(made) == 4 and f"/web/jobs/{job}" in page and f"/web/jobs/{job}" not in first.text

    seed.add_subject(app, "OTHER", 1.7, 70.0)  # a change elsewhere: not this page's stamp
    clinician.get("/web/subjects/CACHED")
    assert len(made) == 4
    built = admin.post(
        "/web/normal-sets", data={"key": "lab-cached", "title": "One", "subjects": "CACHED S002"}
    )
    assert built.status_code == 303, built.text
    clinician.get("/web/subjects/CACHED")
    assert len(made) == 5  # a lab normal set added (the page offers it)
    assert client(served, "clinician").get("/web/subjects/NOPE-CACHED").status_code == 404
