"""`gaitlab bench web`: server time of the clinician pages (issue 6: a list of 1,000 subjects in < 200 ms).

Builds a throw-away SQLite data directory with 1,000 subjects (two trials each, in different states,
and a fit row for every tenth), then asks the service's own app (in process, no network) for
`/web/subjects` REPEATS times and reads the server's time from the page's `Server-Timing` header.
The list is compared with the issue's goal (200 ms); the subject report page of a subject with a
real processed trial (PiG_Motion3_FF.c3d, 17 SVG charts) is compared with its JSON report
(`GET /subjects/{id}/report`), measured in the same run.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
from fastapi import FastAPI
from fastapi.testclient import TestClient

from gaitlab.app.api.main import create_app
from gaitlab.app.benchmarks.process import REPO
from gaitlab.app.core.config import load_settings
from gaitlab.app.core.security import create_token
from gaitlab.app.db.migrate import upgrade_to_head
from gaitlab.app.db.models import Fit, Role, Subject, Trial, TrialState
from gaitlab.pipeline.process import process_trial

REPEATS = 9
SUBJECTS = 1000
GOAL_MS = 200.0


def _server_ms(response: httpx.Response) -> float:
    return float(response.headers["server-timing"].split("dur=")[1])


def _seed(app: FastAPI) -> str:
    states = list(TrialState)
    with app.state.db.write() as session:
        subjects = [
            Subject(code=f"S{i:04d}", height_m=1.6 + (i % 40) / 100, mass_kg=50.0 + i % 45, document={})
            for i in range(SUBJECTS)
        ]
        session.add_all(subjects)
        session.flush()
        session.add_all(
            [
                Trial(
                    subject_id=s.id,
                    sha256=f"{s.id:032d}{k:032d}",
                    kind="walk",
                    file_name="t.c3d",
                    size_bytes=1,
                    file_format="c3d",
                    state=states[(s.id + k) % len(states)],
                )
                for s in subjects
                for k in range(2)
            ]
        )
        session.add_all(
            [Fit(subject_id=s.id, model="sum", document={}, provenance={}) for s in subjects[::10]]
        )
        _, secret = create_token(session, Role.clinician, "bench")
    return secret


def _median_ms(client: TestClient, path: str, headers: dict[str, str] | None = None) -> tuple[float, float]:
    client.get(path, headers=headers)  # warm templates and caches
    server, wall = [], []
    for _ in range(REPEATS):
        started = time.perf_counter()
        response = client.get(path, headers=headers)
        wall.append((time.perf_counter() - started) * 1000)
        server.append(_server_ms(response) if "server-timing" in response.headers else wall[-1])
    return statistics.median(server), statistics.median(wall)


def run() -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory() as folder:
        settings = load_settings(environ={"GAITLAB_DATA_DIR": str(Path(folder) / "data")}, dotenv=None)
        app = create_app(settings)
        upgrade_to_head(settings.url)
        secret = _seed(app)
        client = TestClient(app, follow_redirects=False)
        client.post("/web/sign-in", data={"token": secret})
        list_server, list_wall = _median_ms(client, "/web/subjects")
        page_ms, json_ms = _report_ms(app, client, secret)
        app.state.db.dispose()
    return [
        {
            "name": f"/web/subjects, {SUBJECTS} subjects (server time, median of {REPEATS})",
            "value": list_server,
            "unit": "ms",
            "baseline_name": "goal (issue 6)",
            "baseline_value": GOAL_MS,
            "ratio": list_server / GOAL_MS,
            "goal": f"< {GOAL_MS:.0f} ms",
        },
        {
            "name": f"/web/subjects, {SUBJECTS} subjects (client wall time in process)",
            "value": list_wall,
            "unit": "ms",
            "baseline_name": "server time",
            "baseline_value": list_server,
            "ratio": list_wall / list_server if list_server else None,
            "goal": "≈ 1 (no hidden work outside the handler)",
        },
        {
            "name": "subject report page, 1 real trial (wall, median)",
            "value": page_ms,
            "unit": "ms",
            "baseline_name": "its JSON report",
            "baseline_value": json_ms,
            "ratio": page_ms / json_ms if json_ms else None,
            "goal": "< 200 ms",
        },
    ]


def _report_ms(app: FastAPI, client: TestClient, secret: str) -> tuple[float, float]:
    """Wall times of the subject report page and of its JSON report, for a real processed trial."""
    data = REPO / "tests" / "data"
    document = process_trial(data / "PiG_Motion3_FF.c3d", static_path=data / "PiG_Calibration3_FF.c3d")
    with app.state.db.write() as session:
        subject = Subject(code="REPORT", height_m=1.76, mass_kg=74.0, document={"id": "REPORT"})
        session.add(subject)
        session.flush()
        session.add(
            Trial(
                subject_id=subject.id,
                sha256="e" * 64,
                kind="walk",
                file_name="PiG_Motion3_FF.c3d",
                size_bytes=1,
                file_format="c3d",
                state=TrialState.processed,
                result=document.model_dump(mode="json"),
            )
        )
    _, page_ms = _median_ms(client, "/web/subjects/REPORT")
    _, json_ms = _median_ms(client, "/subjects/REPORT/report", headers={"Authorization": f"Bearer {secret}"})
    return page_ms, json_ms


if __name__ == "__main__":  # pragma: no cover
    for figure in run():
        print(figure)
