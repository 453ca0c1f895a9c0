"""Issue 15 item 2 through a real `gaitlab worker` on SQLite and PostgreSQL, on copies of a real
C3D (PlugInC3D.c3d) with label bytes changed: the Latin-1 byte 0xC9 (as old Windows systems write)
in RHEE (`RH\\xC9E`: the heel is then absent, which processing tolerates with a warning) and in
the required RASI (`RA\\xC9I`: processing fails once, with its real reason stored, not "lease
expired"), and the bytes `ff 80 ff` in RCLA (processed). The worker lives on, and GET /trials/{id}
answers 200 for each (before: the worker died storing '\\udcc9', and the `ff 80 ff` trial answered
500 forever: `surrogates not allowed`)."""

from __future__ import annotations

from tests.app.api.test_api import new_subject, upload

from data_paths import real_trial_path
from svc_helpers import start_worker, stop, wait_until


def _mutated(old: bytes, new: bytes) -> bytes:
    data = real_trial_path("PlugInC3D.c3d").read_bytes()
    assert data.count(old) == 1 and len(old) == len(new)
    return data.replace(old, new)


def test_label_bytes_never_kill_a_worker_nor_a_route(client, settings):
    code = new_subject(client)
    files = {
        "heel": _mutated(b"RHEE", b"RH\xc9E"),
        "pelvis": _mutated(b"RASI", b"RA\xc9I"),
        "invalid": _mutated(b"RCLA", b"\xff\x80\xffA"),
    }
    ids = {}
    for name, data in files.items():
        accepted = upload(client, code, "x", data=data, filename=f"{name}.c3d")
        assert accepted.status_code == 201, accepted.text
        ids[name] = accepted.json()["trial_id"]
    worker = start_worker(settings)
    try:

        def final():
            views = {name: client.get(f"/trials/{i}") for name, i in ids.items()}
            done = all(v.json()["state"] in ("processed", "failed") for v in views.values())
            return views if done else None

        views = wait_until(final, 180, "the three trials to be processed or failed", 0.2)
        assert worker.poll() is None, "the worker is still running"
    finally:
        stop(worker)
    assert all(v.status_code == 200 for v in views.values())
    pelvis = views["pelvis"].json()
    assert pelvis["state"] == "failed"
    assert "RASI" in pelvis["error"] and "lease" not in pelvis["error"], pelvis["error"]
    assert "\ufffd" in pelvis["error"] or "\\x" in pelvis["error"]  # the byte, made visible
    job = client.get(f"/jobs/{pelvis['job_id']}").json()
    assert job["attempts"] == 1 and job["state"] == "failed"  # bad input: no retry
    for name in ("heel", "invalid"):
        assert views[name].json()["state"] == "processed", views[name].json()["error"]
        assert views[name].json()["result"]["schema"] == "gaitlab.trial.v1"
    assert client.get(f"/subjects/{code}").status_code == 200
    assert client.get(f"/subjects/{code}/report").status_code == 200
