"""Issue 15 item 2 through a real `gaitlab worker` on SQLite and PostgreSQL: a real C3D
(PlugInC3D.c3d) whose marker label RHEE has the Latin-1 byte 0xC9 (`RH\\xC9E`, as old Windows
systems write it) fails its processing once, with its real reason stored, and the worker lives on;
a copy whose label RCLA has the bytes `ff 80 ff` is processed, and GET /trials/{id} answers 200
(it answered 500 forever before: `surrogates not allowed`)."""
from __future__ import annotations

from data_paths import real_trial_path
from svc_helpers import start_worker, stop, wait_until
from tests.app.api.test_api import new_subject, upload


def _mutated(old: bytes, new: bytes) -> bytes:
    data = real_trial_path("PlugInC3D.c3d").read_bytes()
    assert data.count(old) == 1 and len(old) == len(new)
    return data.replace(old, new)


def test_label_bytes_never_kill_a_worker_nor_a_route(client, settings):
    code = new_subject(client)
    latin1 = upload(client, code, "x", data=_mutated(b"RHEE", b"RH\xc9E"), filename="latin1.c3d")
    invalid = upload(client, code, "x", data=_mutated(b"RCLA", b"\xff\x80\xffA"),
                     filename="invalid.c3d")
    assert latin1.status_code == invalid.status_code == 201, (latin1.text, invalid.text)
    ids = [latin1.json()["trial_id"], invalid.json()["trial_id"]]
    worker = start_worker(settings)
    try:
        def final():
            views = [client.get(f"/trials/{i}") for i in ids]
            return views if all(v.json()["state"] in ("processed", "failed") for v in views) else None
        failed, processed = wait_until(final, 120, "both trials to be processed or failed", 0.2)
        assert worker.poll() is None, "the worker is still running"
    finally:
        stop(worker)
    assert failed.status_code == 200 and failed.json()["state"] == "failed"
    error = failed.json()["error"]
    assert "RHEE" in error and "lease" not in error, error            # the real reason
    job = client.get(f"/jobs/{failed.json()['job_id']}").json()
    assert job["attempts"] == 1 and job["state"] == "failed"            # bad input: no retry
    assert processed.status_code == 200, processed.text
    assert processed.json()["state"] == "processed"
    assert processed.json()["result"]["schema"] == "gaitlab.trial.v1"
    assert client.get(f"/subjects/{code}").status_code == 200
    assert client.get(f"/subjects/{code}/report").status_code == 200
