"""The export routes on both engines with real C3D files: a processed trial as PDF (application/pdf,
its pages rendered), CSV, the C3D with gaitlab's outputs (read back with ezc3d), OpenSim files, a
figure; a visit's trials pooled; problems for an unprocessed trial, a CSV trial as C3D, a bad
format; `read` is enough, a missing token is 401; downloads are audited."""

from __future__ import annotations

import csv
import io
import logging

import ezc3d
import pytest

from gaitlab.app.jobs.worker import drain
from tests.app.api.test_api import assert_problem, new_subject, upload

from svc_helpers import auth


@pytest.fixture
def processed(client, settings):
    code = new_subject(client)
    upload(client, code, "PiG_Calibration3_FF.c3d", kind="static")
    walk = upload(client, code, "PiG_Motion3_FF.c3d").json()
    assert drain(settings) == 2
    return code, walk


def test_trial_exports(client, processed, tmp_path, tokens, caplog):
    code, walk = processed
    trial_id = walk["trial_id"]
    with caplog.at_level(logging.INFO):
        pdf = client.get(
            f"/trials/{trial_id}/export",
            params={"format": "pdf", "normal_set": "winter-biomac"},
            headers=auth(tokens["clinician"]),
        )
    assert pdf.status_code == 200, pdf.text
    assert pdf.headers["content-type"] == "application/pdf" and pdf.content.startswith(b"%PDF")
    assert f'filename="{code}-trial{trial_id}.pdf"' in pdf.headers["content-disposition"]
    assert any("trial.export" in r.getMessage() and "format=pdf" in r.getMessage() for r in caplog.records)
    pdfium = pytest.importorskip("pypdfium2", reason="pypdfium2 (the test extra) renders the PDF")
    (tmp_path / "api.pdf").write_bytes(pdf.content)
    document = pdfium.PdfDocument(pdf.content)
    assert len(document) == 2
    text = document[0].get_textpage().get_text_range()
    assert code in text and "Cadence" in text and "PiG_Motion3_FF.c3d" in text and "1.76 m / 74.0 kg" in text
    document[0].render(scale=1.2).to_pil().save(tmp_path / "api-page1.png")
    rows = list(
        csv.DictReader(io.StringIO(client.get(f"/trials/{trial_id}/export", params={"format": "csv"}).text))
    )
    assert len(rows) == 101 and "right_ankle_power_W_kg_mean" in rows[0]
    c3d = client.get(f"/trials/{trial_id}/export", params={"format": "c3d"})
    assert c3d.status_code == 200 and c3d.headers["content-type"] == "application/octet-stream"
    (tmp_path / "out.c3d").write_bytes(c3d.content)
    labels = ezc3d.c3d(str(tmp_path / "out.c3d"))["parameters"]["POINT"]["LABELS"]["value"]
    assert "GL_LKneeAngles" in labels and "LKneeAnglesV" in labels
    trc = client.get(f"/trials/{trial_id}/export", params={"format": "trc"})
    assert trc.text.startswith("PathFileType\t4\t(X/Y/Z)")
    mot = client.get(f"/trials/{trial_id}/export", params={"format": "mot"})
    assert mot.text.split("\n")[1] == "version=1"
    png = client.get(f"/trials/{trial_id}/export", params={"format": "png"})
    assert png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    assert_problem(client.get(f"/trials/{trial_id}/export", params={"format": "docx"}), 422)
    assert_problem(client.get(f"/trials/{trial_id}/export", params={"normal_set": "nope"}), 422)
    assert_problem(client.get("/trials/999999/export"), 404)
    assert client.get(f"/trials/{trial_id}/export", headers={"Authorization": ""}).status_code == 401


def test_visit_export_pools_its_trials(client, processed):
    code, walk = processed
    visit_id = walk["visit_id"]
    pdf = client.get(f"/subjects/{code}/visits/{visit_id}/export", params={"format": "pdf"})
    assert pdf.status_code == 200 and pdf.content.startswith(b"%PDF")
    table = list(
        csv.DictReader(
            io.StringIO(
                client.get(f"/subjects/{code}/visits/{visit_id}/export", params={"format": "table-csv"}).text
            )
        )
    )
    cadence = next(r for r in table if r["parameter"] == "cadence_steps_min")
    assert (cadence["left_n"], cadence["right_n"]) == ("2", "2") and 105 < float(cadence["left_mean"]) < 118
    assert_problem(client.get(f"/subjects/{code}/visits/{visit_id}/export", params={"format": "c3d"}), 422)
    pooled = client.get(
        f"/subjects/{code}/visits/{visit_id}/clinical", params={"normal_set": "winter-biomac"}
    )
    assert pooled.status_code == 200, pooled.text
    body = pooled.json()
    assert body["trial_ids"] == [walk["trial_id"]] and body["clinical"]["sides"]["left"]["n_cycles"] == 2
    knee = body["out_of_band"]["sides"]["right"]["knee_flexion_deg"]
    assert knee["comparable"] and 0 <= knee["percent_outside"] <= 100 and "Knee" in body["summaries"]["knee"]
    assert_problem(client.get(f"/subjects/{code}/visits/999999/export"), 404)


def test_an_unprocessed_trial_is_409(client):
    code = new_subject(client)
    walk = upload(client, code, "PiG_Motion3_FF.c3d").json()  # queued, never drained
    assert_problem(client.get(f"/trials/{walk['trial_id']}/export", params={"format": "csv"}), 409)
    assert_problem(client.get(f"/subjects/{code}/visits/{walk['visit_id']}/export"), 409)
