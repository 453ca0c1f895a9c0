"""Problem JSON never carries a file's control or bidi characters (issue 11, fuzz defect (a))."""

from __future__ import annotations


def test_upload_of_hostile_text_gives_a_printable_422(client):
    r = client.post(
        "/subjects", json={"schema": "gaitlab.subject.v1", "id": "T01", "height_m": 1.7, "mass_kg": 70.0}
    )
    assert r.status_code == 201, r.text
    hostile = "\x1b[2J\x1b]0;pwned\x07\u202eTrajectories,x\n".encode() + b"\xff\x80\xff\n"
    r = client.post(
        "/subjects/T01/trials", params={"kind": "walk"}, files={"file": ("trial.csv", hostile, "text/csv")}
    )
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail.isprintable() and "\x1b" not in detail and "\u202e" not in detail
    assert "neither a C3D file nor a Vicon Nexus CSV" in detail
