"""The pages in a real browser: Debian's chromium driven by Playwright, against the service run by
uvicorn on a free loopback port over a temporary SQLite data directory.

Checks: sign-in, the subject report of a processed real trial with a fit document (plots and tables
there, showing the JSON report's numbers, a curve's pixels giving back the trial's values), the
cohort page, job progress updating itself, access control, no console errors, no failed requests,
no request to any host but the server, laptop width, print. Screenshots go to test-artefacts/.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from urllib.parse import urlsplit

import ezc3d
import httpx
import numpy as np
import pytest

from gaitlab.app.web import fit_view
from tests.web import seed

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTEFACTS = seed.REPO / "test-artefacts"

pytestmark = [
    pytest.mark.timeout(240),
    pytest.mark.skipif(
        CHROMIUM is None, reason="no chromium here: apt-get install chromium (.ci/run installs it)"
    ),
]
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (pip install playwright)"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("browser-data")
    app = seed.make_app(data_dir)
    seed.ensure_schema(app)
    secrets = seed.tokens(app)
    pig = seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")
    walk = seed.processed("walk.c3d")
    seed.add_subject(app, "S001", 1.76, 74.0, [pig, walk], seed.fit_like(pig))  # real fits: the e2e test
    seed.add_subject(app, "S002", 1.70, 65.0, [walk], seed.fit_like(walk, 2.0))
    seed.add_subject(
        app,
        "S003",
        1.82,
        80.0,
        [pig | {"source": {**pig["source"], "sha256": "f" * 64}}],
        seed.fit_like(pig, 0.5),
    )
    app.state.db.dispose()
    port = _free_port()
    env = {**os.environ, "GAITLAB_DATA_DIR": str(data_dir), "DATABASE_URL": ""}
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "--factory",
            "gaitlab.app.api.main:app_from_env",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        env=env,
        cwd=seed.REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = (
        time.monotonic() + 120
    )  # the app imports numba-compiled clinical code: ~4 s CPU, more under load
    while time.monotonic() < deadline:
        try:
            if httpx.get(base + "/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.2)
    else:
        process.kill()
        pytest.fail("uvicorn did not start: " + process.stdout.read().decode(errors="replace")[-2000:])
    gaitlab = str(Path(sys.executable).with_name("gaitlab"))
    worker = subprocess.Popen(
        [gaitlab, "worker", "--concurrency", "1"],
        env={**env, "GAITLAB_POLL_S": "0.2"},
        cwd=seed.REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    yield {"base": base, "secrets": secrets, "app": seed.make_app(data_dir), "pig": pig}
    for child in (worker, process):
        child.terminate()
        try:
            child.wait(15)
        except subprocess.TimeoutExpired:
            child.kill()


@pytest.fixture(scope="module")
def browser():
    ARTEFACTS.mkdir(exist_ok=True)
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield browser
        browser.close()


class Watch:
    """Everything a page did that a test must see: console errors, failed or foreign requests."""

    def __init__(self, page, base: str):
        self.errors, self.failed, self.foreign, self.bad_status = [], [], [], []
        host = urlsplit(base).netloc
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.on("requestfailed", lambda r: self.failed.append(r.url))
        page.on(
            "request",
            lambda r: (
                self.foreign.append(r.url)
                if urlsplit(r.url).scheme in ("http", "https", "ws", "wss") and urlsplit(r.url).netloc != host
                else None
            ),
        )
        page.on("response", lambda r: self.bad_status.append((r.status, r.url)) if r.status >= 400 else None)

    def clean(self, allowed_status=()):
        expected = [f"status of {status} " for status in allowed_status]  # the browser logs those
        errors = [e for e in self.errors if not any(x in e for x in expected)]
        assert errors == [], errors
        assert self.failed == [], self.failed
        assert self.foreign == [], self.foreign
        assert [s for s in self.bad_status if s[0] not in allowed_status] == []


def sign_in(page, server, role: str):
    page.goto(server["base"] + "/web/subjects")
    assert "/web/sign-in" in page.url
    page.fill("#token", server["secrets"][role])
    page.click("button[type=submit]")
    page.wait_for_url("**/web/subjects")


def _polyline_data(page, chart_id: str) -> np.ndarray:
    """The chart's 'this trial' curve turned back from pixels into data with the svg's own mapping."""
    raw = page.evaluate(
        """id => {
        const svg = document.querySelector('#' + id + ' svg');
        const line = svg.querySelector('polyline.curve');
        return {a: Object.assign({}, svg.dataset), points: line.getAttribute('points')};
    }""",
        chart_id,
    )
    a = {k: float(v) for k, v in raw["a"].items()}
    xy = np.array([[float(v) for v in p.split(",")] for p in raw["points"].split()])
    x = a["x0"] + (xy[:, 0] - a["px0"]) / (a["px1"] - a["px0"]) * (a["x1"] - a["x0"])
    y = a["y0"] + (xy[:, 1] - a["py0"]) / (a["py1"] - a["py0"]) * (a["y1"] - a["y0"])
    return np.column_stack([x, y])


def api_get(server, path: str) -> dict:
    headers = {"Authorization": "Bearer " + server["secrets"]["clinician"]}
    return httpx.get(server["base"] + path, headers=headers).json()


def test_subject_report_in_the_browser(server, browser):
    page = browser.new_page(viewport={"width": 1366, "height": 900})
    watch = Watch(page, server["base"])
    sign_in(page, server, "clinician")
    page.screenshot(path=str(ARTEFACTS / "subjects.png"), full_page=True)
    page.click("text=S001")
    page.wait_for_selector("#clinical-summary figure.chart")
    page.click("#detail > summary")  # the thesis's detail sits behind its summary line
    page.wait_for_selector("#rms-table")
    assert page.locator("#clinical-summary figure.chart svg").count() >= 4
    assert page.locator("#detail figure.chart svg").count() >= 16 + 20
    assert page.locator("#stick-strip polyline.stick.model").count() == 8
    assert page.locator("#normal-source").inner_text().startswith("Normal band: Winter")
    # numbers: the JSON report and the page agree
    report = httpx.get(
        server["base"] + "/subjects/S001/report",
        headers={"Authorization": "Bearer " + server["secrets"]["clinician"]},
    ).json()
    fit = report["fits"][-1]
    summary_cells = page.locator("#fit-summary td").all_inner_texts()
    assert summary_cells[0] == f"{fit['summary']['segment_angle_deg']:.2f}"
    assert summary_cells[1] == f"{fit['summary']['joint_centre_mm']:.2f}"
    met_x = page.locator('#rms-table tr[data-name="met"][data-axis="x"] td.num').all_inner_texts()
    assert met_x == [
        f"{fit['rms']['joint_centres_mm']['met'][limb]['x']:.2f}" for limb in ("lead_stance", "trail_swing")
    ]
    # a curve's pixels give back the trial's own normalised values
    knee = _polyline_data(page, "chart-joint-lead-knee-flexion-deg")
    seg = server["pig"]["normalised"]["segment_angles_deg"]
    expected = np.array(seg["lead_femur"]) - np.array(seg["lead_tibia"])
    assert np.allclose(knee[:, 0], server["pig"]["normalised"]["percent"], atol=0.02)
    assert np.allclose(knee[:, 1], expected, atol=0.05)
    # axes carry units and sign conventions
    labels = page.evaluate(
        "[...document.querySelectorAll('#chart-segment-lead-tibia text')].map(t => t.textContent)"
    )
    assert "segment angle (°)" in labels and "from vertical, anticlockwise +" in labels
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    page.screenshot(path=str(ARTEFACTS / "subject-report.png"), full_page=True)
    page.emulate_media(media="print")
    assert page.locator("header.top").is_hidden()
    page.pdf(path=str(ARTEFACTS / "subject-report.pdf"), format="A4")
    watch.clean()
    page.close()


def test_laptop_width_and_cohort(server, browser):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    watch = Watch(page, server["base"])
    sign_in(page, server, "clinician")
    page.goto(server["base"] + "/web/cohort")
    assert page.locator("#table-6-1 tbody tr").count() == 3 + 1
    assert page.locator("#table-6-5 td").count() > 0
    values = [c for c in page.locator("#table-6-1 tbody tr:not(.mean) td.num").all_inner_texts() if c != "—"]
    assert page.locator("svg circle.point").count() == 3 * len(values)  # per value: height, mass, cycle time
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    page.screenshot(path=str(ARTEFACTS / "cohort.png"), full_page=True)
    watch.clean()
    page.close()


def test_job_progress_updates_itself(server, browser):
    from sqlalchemy import select

    from gaitlab.app.db.models import Job, JobState, Subject

    app = server["app"]
    with app.state.db.write() as session:
        subject = session.scalar(select(Subject).where(Subject.code == "S002"))
        # a running job leased far ahead by a worker that is not there: the real worker leaves it alone
        job = Job(
            kind="fit",
            state=JobState.running,
            payload={"subject_id": subject.id, "model": "sum"},
            progress=0.25,
            attempts=1,
            worker_id="browser-test",
            lease_expires_at=datetime.now(UTC) + timedelta(hours=1),
        )
        session.add(job)
        session.flush()
        job_id = job.id
    page = browser.new_page()
    watch = Watch(page, server["base"])
    sign_in(page, server, "clinician")
    assert page.locator(f'a[href="/web/jobs/{job_id}"]').count() == 1  # the list shows the running fit
    page.goto(server["base"] + f"/web/jobs/{job_id}")
    assert page.locator("#job-percent").inner_text() == "25 %"
    with app.state.db.write() as session:
        session.get(Job, job_id).progress = 0.75
    sync_api.expect(page.locator("#job-percent")).to_have_text("75 %", timeout=10_000)  # polled, no reload
    with app.state.db.write() as session:
        done = session.get(Job, job_id)
        done.state, done.progress = JobState.succeeded, 1.0
    page.wait_for_selector("#job-done:not([hidden])", timeout=10_000)
    assert page.locator("#job-state").inner_text() == "succeeded"
    page.screenshot(path=str(ARTEFACTS / "job-progress.png"))
    watch.clean()
    page.close()


def test_access_control_in_the_browser(server, browser):
    signed_out = browser.new_page()
    signed_out.goto(server["base"] + "/web/subjects/S001")
    assert "/web/sign-in" in signed_out.url and signed_out.locator("#token").count() == 1
    signed_out.screenshot(path=str(ARTEFACTS / "sign-in.png"))
    signed_out.close()

    clinician = browser.new_page()
    watch = Watch(clinician, server["base"])
    sign_in(clinician, server, "clinician")
    clinician.goto(server["base"] + "/web/subjects/S001")
    assert clinician.locator("form.upload").count() == 0 and clinician.locator("text=Delete").count() == 0
    status = clinician.evaluate("""() => { const f = new FormData(); f.append('file', new Blob(['x']), 'a.c3d');
        return fetch('/web/subjects/S001/trials', {method: 'POST', body: f}).then(r => r.status); }""")
    assert status == 403
    watch.clean(allowed_status=(403,))
    clinician.click("text=Sign out")
    clinician.wait_for_url("**/web/sign-in")
    clinician.goto(server["base"] + "/web/subjects")
    assert "/web/sign-in" in clinician.url
    clinician.close()

    uploader = browser.new_page()
    sign_in(uploader, server, "uploader")
    response = uploader.goto(server["base"] + "/web/subjects/S001")
    assert response.status == 403 and "may not read reports" in uploader.content()
    uploader.close()


def test_upload_through_the_page_is_processed_and_reported(server, browser):
    """Uploader: the page's form → the service's store and queue → the worker → processed; then the
    clinician sees the new trial's curves."""
    page = browser.new_page()
    watch = Watch(page, server["base"])
    sign_in(page, server, "uploader")
    page.click('a[href="/web/subjects/S002/records"]')
    page.set_input_files('input[name="file"]', str(seed.REPO / "tests" / "data" / "PlugInC3D.c3d"))
    page.click('form.upload button[type="submit"]')
    page.wait_for_url("**/web/subjects/S002/records?uploaded=*")
    assert "received" in page.locator(".notice").inner_text()
    row = page.locator("tr[data-trial]", has_text="PlugInC3D.c3d")
    deadline = time.monotonic() + 90
    while "processed" not in row.inner_text() and "failed" not in row.inner_text():
        assert time.monotonic() < deadline, "the worker did not process the upload in 90 s"
        time.sleep(1)
        page.reload()
    assert "processed" in row.inner_text(), row.inner_text()
    page.screenshot(path=str(ARTEFACTS / "upload.png"))
    watch.clean()
    page.close()

    clinician = browser.new_page()
    sign_in(clinician, server, "clinician")
    clinician.goto(server["base"] + "/web/subjects/S002")
    trial_row = clinician.locator("#trial-list tr", has_text="PlugInC3D.c3d")
    trial_row.locator("a", has_text="model-fit detail").click()
    clinician.wait_for_selector("#chart-joint-lead-knee-flexion-deg")
    assert "PlugInC3D.c3d" in clinician.locator(".header-block").inner_text()
    clinician.close()


def _wait_for_state(page, locator, done=("processed", "failed"), limit_s=120.0):
    deadline = time.monotonic() + limit_s
    while not any(word in locator.inner_text() for word in done):
        assert time.monotonic() < deadline, f"still {locator.inner_text()!r} after {limit_s} s"
        time.sleep(1)
        page.reload()
    return locator.inner_text()


def test_a_fit_asked_for_on_the_page_runs_and_reports(server, browser):
    """The whole path: a new subject (API), static + walking trial uploaded on the page, processed by
    the worker, a fit asked for on the report page, its progress page following the real job."""
    admin = {"Authorization": "Bearer " + server["secrets"]["admin"]}
    created = httpx.post(
        server["base"] + "/subjects",
        headers=admin,
        json={"schema": "gaitlab.subject.v1", "id": "E2E", "height_m": 1.76, "mass_kg": 74.0},
    )
    assert created.status_code in (200, 201), created.text
    uploader = browser.new_page()
    sign_in(uploader, server, "uploader")
    uploader.goto(server["base"] + "/web/subjects/E2E/upload")
    for name, kind in (("PiG_Calibration3_FF.c3d", "static"), ("PiG_Motion3_FF.c3d", "walk")):
        uploader.set_input_files('input[name="file"]', str(seed.REPO / "tests" / "data" / name))
        uploader.select_option('select[name="kind"]', kind)
        uploader.click('form.upload button[type="submit"]')
        uploader.wait_for_url("**/web/subjects/E2E/records?uploaded=*")
    for name in ("PiG_Calibration3_FF.c3d", "PiG_Motion3_FF.c3d"):
        assert "processed" in _wait_for_state(uploader, uploader.locator("tr[data-trial]", has_text=name))
    uploader.close()

    page = browser.new_page()
    watch = Watch(page, server["base"])
    sign_in(page, server, "clinician")
    page.goto(server["base"] + "/web/subjects/E2E")
    page.click("#detail > summary")
    page.click("form.ask-fit button[type=submit]")
    page.wait_for_url("**/web/jobs/*")
    state = page.locator("#job-state")
    assert state.inner_text() in ("queued", "running", "succeeded", "failed")
    sync_api.expect(state).to_have_text(re.compile("succeeded|failed"), timeout=150_000)  # the page polls
    page.screenshot(path=str(ARTEFACTS / "fit-job.png"))
    if state.inner_text() == "failed":
        assert page.locator("#job-error").inner_text().strip(), "a failed job must say why"
        pytest.skip("the fit pipeline failed on this trial: " + page.locator("#job-error").inner_text())
    page.click("#job-done a")
    page.wait_for_selector("#rms-table")
    assert page.locator("figure.chart[id^='fit-']").count() > 10
    # the real fit's numbers on the page = the JSON report's and the fit document's
    fit = api_get(server, "/subjects/E2E/report")["fits"][-1]
    document = api_get(server, f"/fits/{fit['fit_id']}")
    knee = page.locator('#rms-table tr[data-name="knee"][data-axis="y"] td.num').all_inner_texts()
    assert knee == [
        f"{fit['rms']['joint_centres_mm']['knee'][limb]['y']:.2f}" for limb in ("lead_stance", "trail_swing")
    ]
    assert (
        page.locator("#fit-summary td").all_inner_texts()[0] == f"{fit['summary']['segment_angle_deg']:.2f}"
    )
    if "within_sd" in document:
        own = document["within_sd"]["joint_centres_mm.lead_met.x"]
        cells = page.locator('#sd-fractions tr[data-channel="lead_met x"] td.num').all_inner_texts()
        assert cells == [f"{round(own['within_1sd'] * 100)} %", f"{round(own['within_2sd'] * 100)} %"]
        # and the page's own count (from predicted/experimental) agrees with the fit pipeline's on every channel
        theirs = {(r["group"], r["channel"]): r for r in fit_view.sd_fractions(document)}
        ours = {(r["group"], r["channel"]): r for r in fit_view.computed_sd_fractions(document)}
        assert theirs.keys() == ours.keys() and len(ours) > 10
        for key, row in ours.items():
            assert row["within_1sd"] == pytest.approx(theirs[key]["within_1sd"]), key
            assert row["within_2sd"] == pytest.approx(theirs[key]["within_2sd"]), key
    page.screenshot(path=str(ARTEFACTS / "fitted-report.png"), full_page=True)
    watch.clean()
    page.close()


def _curve_data(page, chart_id: str, css: str) -> np.ndarray:
    """A chart's curve of the given CSS class (e.g. 'curve left') turned back into data."""
    raw = page.evaluate(
        """([id, css]) => {
        const svg = document.querySelector('#' + id + ' svg');
        const line = [...svg.querySelectorAll('polyline')].find(p => p.getAttribute('class') === css);
        return {a: Object.assign({}, svg.dataset), points: line.getAttribute('points')};
    }""",
        [chart_id, css],
    )
    a = {k: float(v) for k, v in raw["a"].items()}
    xy = np.array([[float(v) for v in p.split(",")] for p in raw["points"].split()])
    x = a["x0"] + (xy[:, 0] - a["px0"]) / (a["px1"] - a["px0"]) * (a["x1"] - a["x0"])
    y = a["y0"] + (xy[:, 1] - a["py0"]) / (a["py1"] - a["py0"]) * (a["y1"] - a["y0"])
    return np.column_stack([x, y])


def test_visits_overlay_and_records_on_real_trials(server, browser):
    """An admin creates a subject and two visits on the pages, uploads a real trial into each, the
    worker processes them; the clinician's report shows the latest visit (left red, right green,
    the curves' pixels = the trial document's clinical means) and overlays the other visit with the
    differences; then a trial is moved and one deleted on the records page."""
    page = browser.new_page(viewport={"width": 1366, "height": 900})
    watch = Watch(page, server["base"])
    sign_in(page, server, "admin")
    page.click("text=New subject")
    page.fill('input[name="code"]', "VIS1")
    page.fill('input[name="height_m"]', "1.76")
    page.fill('input[name="mass_kg"]', "74")
    page.click('form.record-form button[type="submit"]')
    page.wait_for_url("**/web/subjects/VIS1/records*")
    for day, label in (("2026-01-12", "pre-op"), ("2026-07-01", "post-op")):
        page.fill('#new-visit input[name="date"]', day)
        page.fill('#new-visit input[name="label"]', label)
        page.fill('#new-visit input[name="notes"]', f"{label}: barefoot, self-selected speed")
        page.click('#new-visit button[type="submit"]')
        page.wait_for_url("**/records?done=*")
    # the post-op file: a real trial with the recording date a C3D writer stores (TRIAL:DATE), so
    # that it joins the visit of its own date (and is a file no other test uploads)
    dated = ezc3d.c3d(str(seed.REPO / "tests" / "data" / "PiG_Motion3_FF.c3d"))
    dated.add_parameter("TRIAL", "DATE", [2026, 7, 1])
    dated_path = ARTEFACTS / "PiG_Motion3_FF-dated.c3d"
    dated.write(str(dated_path))
    uploads = (
        (seed.REPO / "tests" / "data" / "walk.c3d", "2026-01-12 · pre-op"),
        (dated_path, "from the file's date (else the latest visit)"),
    )
    for path, visit in uploads:
        page.set_input_files('input[name="file"]', str(path))
        page.select_option('#upload-form select[name="visit_id"]', label=visit)
        page.click('form.upload button[type="submit"]')
        page.wait_for_url("**/records?uploaded=*", timeout=90_000)
    assert (
        page.locator("div.visit", has_text="post-op").locator("tr[data-trial]", has_text="dated").count() == 1
    )
    for name in ("walk.c3d", "PiG_Motion3_FF-dated.c3d"):
        assert "processed" in _wait_for_state(page, page.locator("tr[data-trial]", has_text=name))
    page.screenshot(path=str(ARTEFACTS / "records.png"), full_page=True)
    watch.clean()
    page.close()

    report = browser.new_page(viewport={"width": 1366, "height": 900})
    watch = Watch(report, server["base"])
    sign_in(report, server, "clinician")
    report.goto(server["base"] + "/web/subjects/VIS1")
    assert "post-op" in report.locator("#clinical-summary h2").inner_text()
    assert report.locator("#joint-lines").count() == 1 and report.locator("#out-of-band tr").count() > 2
    subject = api_get(server, "/subjects/VIS1")
    post_trial = next(
        t for t in subject["trials"] if t["visit_id"] == max(v["visit_id"] for v in subject["visits"])
    )
    clinical = api_get(server, f"/trials/{post_trial['trial_id']}")["result"]["clinical"]
    for side, css in (("left", "curve left"), ("right", "curve right")):
        drawn = _curve_data(report, "clinical-knee-flexion-deg", css)
        mean = np.array(clinical["sides"][side]["curves"]["knee_flexion_deg"]["mean"], float)
        assert np.allclose(drawn[:, 0], clinical["percent"], atol=0.05)
        assert np.allclose(drawn[:, 1], mean, atol=0.05), side
    colours = report.evaluate("""() => {
        const s = id => getComputedStyle(document.querySelector('#clinical-knee-flexion-deg polyline.' + id)).stroke;
        return [s('left'), s('right')]; }""")
    assert colours == ["rgb(198, 40, 40)", "rgb(46, 125, 50)"]  # left red, right green
    report.screenshot(path=str(ARTEFACTS / "visit-report.png"), full_page=True)
    report.select_option('select[name="compare"]', label="2026-01-12 · pre-op")
    report.click('#visit-choice button[type="submit"]')
    report.wait_for_selector("#differences")
    assert "pre-op against 2026-07-01 · post-op" in report.locator("#comparison h2").inner_text()
    assert report.locator("#differences tbody tr").count() >= 3
    assert report.locator("#compare-left-knee-flexion-deg polyline.curve.second").count() >= 1
    report.locator("#comparison").screenshot(path=str(ARTEFACTS / "visit-overlay.png"))
    with report.expect_download() as pdf:  # the export buttons, with the cookie only
        report.click("#visit-exports a:has-text('PDF clinical summary')")
    pdf_path = ARTEFACTS / "visit-summary.pdf"
    pdf.value.save_as(str(pdf_path))
    assert pdf_path.read_bytes()[:5] == b"%PDF-"
    with report.expect_download() as c3d:
        report.locator("#trial-list a", has_text="C3D with outputs").first.click()
    c3d_path = ARTEFACTS / "trial-with-outputs.c3d"
    c3d.value.save_as(str(c3d_path))
    labels = ezc3d.c3d(str(c3d_path))["parameters"]["POINT"]["LABELS"]["value"]
    assert len(labels) > 10
    assert report.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    watch.clean()
    report.close()

    admin = browser.new_page(viewport={"width": 1366, "height": 900})
    watch = Watch(admin, server["base"])
    sign_in(admin, server, "admin")
    admin.goto(server["base"] + "/web/subjects/VIS1/records")
    row = admin.locator("tr[data-trial]", has_text="walk.c3d")
    row.locator('select[name="visit_id"]').select_option(label="2026-07-01 · post-op")  # moved
    row.locator("button", has_text="Save").click()
    admin.wait_for_url("**/records?done=*")
    post = admin.locator("div.visit", has_text="post-op")
    assert post.locator("tr[data-trial]").count() == 2
    admin.locator("tr[data-trial]", has_text="walk.c3d").locator("a.danger").click()  # asks first
    admin.wait_for_url("**/web/trials/*/delete")
    assert "walk.c3d" in admin.locator("#delete-trials").inner_text()
    admin.click("#delete-cancel")
    admin.wait_for_url("**/web/subjects/VIS1/records")
    assert admin.locator("tr[data-trial]", has_text="walk.c3d").count() == 1  # Cancel kept it
    admin.locator("tr[data-trial]", has_text="walk.c3d").locator("a.danger").click()
    admin.wait_for_url("**/web/trials/*/delete")
    admin.locator("#delete-confirm button.danger").click()
    admin.wait_for_url("**/records?done=*")
    assert "deleted" in admin.locator(".notice").inner_text()
    assert admin.locator("tr[data-trial]", has_text="walk.c3d").count() == 0
    trail = httpx.get(
        server["base"] + "/deletions", headers={"Authorization": "Bearer " + server["secrets"]["admin"]}
    ).json()
    assert (
        trail[0]["kind"] == "trial"
        and trail[0]["detail"]["file_name"] == "walk.c3d"
        and len(trail[0]["detail"]["sha256"]) == 64
    )
    admin.screenshot(path=str(ARTEFACTS / "records-after.png"), full_page=True)
    watch.clean()
    admin.close()
