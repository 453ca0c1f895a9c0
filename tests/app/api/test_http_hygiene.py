"""Issue 15 regressions: a 405 names in `Allow` every method its path serves (read from the
OpenAPI document, not from the code that answers); no answer shows an absolute server path; a
file name with bidirectional-control or invisible characters is refused with a printable detail."""

from __future__ import annotations

import re

import pytest

from gaitlab.app.jobs.worker import drain
from tests.app.api.test_api import assert_problem, new_subject, upload

METHODS = ("GET", "POST", "PUT", "PATCH", "DELETE")


def _concrete(path: str) -> str:
    return re.sub(r"\{[^}]+\}", "1", path)


def test_405_allow_lists_every_method_of_the_path(client):
    paths = client.get("/openapi.json").json()["paths"]
    checked = 0
    for path, operations in paths.items():
        served = {method.upper() for method in operations if method.upper() in METHODS}
        expected = served | ({"HEAD"} if "GET" in served else set())
        for method in (m for m in METHODS if m not in served):
            r = client.request(method, _concrete(path))
            body = assert_problem(r, 405)
            assert set(r.headers["allow"].split(", ")) == expected, (method, path, r.headers["allow"])
            assert method in body["detail"] and r.headers["allow"] in body["detail"]
            checked += 1
    assert checked > 40  # every API path, each with the methods it does not serve
    # a path served by two routes (GET and POST /subjects/{id}/report are two functions)
    assert client.delete("/subjects/S1/report").headers["allow"] == "GET, HEAD, POST"


def test_no_answer_shows_an_absolute_server_path(client, settings, db):
    """A stored file gone from the disk: the processing job fails with the open()'s error, which
    names the file by its absolute path; the trial, its job and the report show its last part."""
    code = new_subject(client)
    trial = upload(client, code, "PiG_Motion3_FF.c3d").json()
    stored = next(p for p in settings.uploads_dir.rglob(trial["sha256"]))
    stored.unlink()
    drain(settings)
    shown = client.get(f"/trials/{trial['trial_id']}").json()
    assert shown["state"] == "failed" and trial["sha256"] in shown["error"], shown
    job = client.get(f"/jobs/{shown['job_id']}").json()
    report = client.get(f"/subjects/{code}/report").text
    page = client.get(f"/subjects/{code}/report", headers={"Accept": "text/html"}).text
    for text in (shown["error"], str(job), report, page):
        assert str(settings.data_dir) not in text and str(settings.uploads_dir) not in text
        assert not re.search(r"(?<![\w.:/])/(tmp|home|work|var|srv)/", text), text[:300]


@pytest.mark.parametrize(
    "name",
    [
        "walk\u202egpj.c3d",  # RIGHT-TO-LEFT OVERRIDE: would show as walkd3c.jpg
        "walk\u2067x\u2069.c3d",  # RIGHT-TO-LEFT ISOLATE … POP DIRECTIONAL ISOLATE
        "wa\u200blk.c3d",  # ZERO WIDTH SPACE
        "walk\u200f.c3d",  # RIGHT-TO-LEFT MARK
    ],
)
def test_bidi_and_invisible_characters_in_a_file_name_are_refused(client, name):
    code = new_subject(client, "BIDI")
    body = assert_problem(upload(client, code, "PiG_Motion3_FF.c3d", filename=name), 422)
    assert body["detail"].isprintable() and not any(ch in body["detail"] for ch in name if not ch.isascii())
    assert "plain characters" in body["detail"]
    assert client.get(f"/subjects/{code}/report").json()["trials"] == []  # nothing stored
