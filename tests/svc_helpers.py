"""Helpers for the service tests (fixtures are in conftest.py): PostgreSQL test databases,
settings with short leases, subprocess environments, waiting."""

from __future__ import annotations

import os
import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from gaitlab.app.core.config import Settings
from gaitlab.app.db.models import Subject, Trial, TrialState

PG_HOST, PG_PORT = "127.0.0.1", 5432
PG_ADMIN_URL = os.environ.get("GAITLAB_TEST_PG_ADMIN", f"postgresql://postgres@{PG_HOST}:{PG_PORT}/test")
REPO = Path(__file__).resolve().parents[1]
GAITLAB = [sys.executable, "-m", "gaitlab.app"]


def postgres_reachable() -> str | None:
    """None when the server answers, else why not."""
    try:
        import psycopg

        with psycopg.connect(PG_ADMIN_URL, connect_timeout=3):
            return None
    except Exception as error:  # any failure means: skip, saying why
        return f"PostgreSQL at {PG_HOST}:{PG_PORT} is not reachable ({type(error).__name__}: {error})"


def create_pg_database(template: str | None = None, prefix: str = "gaitlab_test") -> tuple[str, str]:
    """A new database (name, SQLAlchemy URL): empty, or a copy of `template` (a database nobody is
    connected to; PostgreSQL copies its files, far quicker than running the migrations again)."""
    import psycopg

    name = f"{prefix}_{secrets.token_hex(6)}"
    copy = f' TEMPLATE "{template}"' if template else ""
    with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
        for attempt in range(50):
            try:
                conn.execute(f'CREATE DATABASE "{name}"{copy}')
                break
            except psycopg.errors.ObjectInUse:  # the template is briefly busy (autovacuum): again
                if attempt == 49:
                    raise
                time.sleep(0.1)
    return name, pg_url(name)


def pg_url(name: str) -> str:
    return PG_ADMIN_URL.rsplit("/", 1)[0].replace("postgresql://", "postgresql+psycopg://") + "/" + name


def drop_pg_database(name: str) -> None:
    import psycopg

    with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def fast_settings(data_dir: Path, database_url: str, **changes) -> Settings:
    values = {
        "data_dir": data_dir,
        "database_url": database_url,
        "lease_s": 1.5,
        "heartbeat_s": 0.2,
        "poll_s": 0.05,
        "backoff_s": 0.05,
        "max_attempts": 3,
        "job_time_limit_s": 60.0,
        "job_memory_mb": 4096,
    }
    values.update(changes)
    return Settings(**values)


def auth(secret: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {secret}"}


def service_env(settings: Settings, **extra) -> dict[str, str]:
    """Environment that makes a `gaitlab` subprocess use these settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GAITLAB_") and k != "DATABASE_URL"}
    env.update(
        {
            "GAITLAB_DATA_DIR": str(settings.data_dir),
            "DATABASE_URL": settings.url,
            "GAITLAB_LEASE_S": str(settings.lease_s),
            "GAITLAB_HEARTBEAT_S": str(settings.heartbeat_s),
            "GAITLAB_POLL_S": str(settings.poll_s),
            "GAITLAB_BACKOFF_S": str(settings.backoff_s),
            "GAITLAB_MAX_ATTEMPTS": str(settings.max_attempts),
            "GAITLAB_JOB_TIME_LIMIT_S": str(settings.job_time_limit_s),
            "GAITLAB_MAX_UPLOAD_MB": str(settings.max_upload_mb),
            "PYTHONPATH": str(REPO),
        }
    )
    env.update(extra)
    return env


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout_s: float, what: str, interval_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def start_worker(settings: Settings, concurrency: int = 1, **env) -> subprocess.Popen:
    """`gaitlab worker` that also knows the test-only job kinds (tests/queue_kinds.py)."""
    env = {
        "GAITLAB_JOB_KIND_MODULES": "queue_kinds",
        "PYTHONPATH": os.pathsep.join((str(REPO), str(REPO / "tests"))),
        **env,
    }
    return subprocess.Popen(
        [*GAITLAB, "worker", "--concurrency", str(concurrency)],
        env=service_env(settings, **env),
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=_log_file(settings, "worker"),
    )


def _log_file(settings: Settings, what: str):
    """An append-only log beside the data dir (read it when a test fails)."""
    settings.data_dir.parent.mkdir(parents=True, exist_ok=True)
    return open(settings.data_dir.parent / f"{what}-{os.getpid()}.log", "ab")


def stop(proc: subprocess.Popen, timeout_s: float = 20.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Server:
    def __init__(
        self, settings, workers: int = 1, api_processes: int = 1, test_kinds: bool = False, **env: str
    ):
        """`env`: more environment for `serve` (e.g. GAITLAB_SHUTDOWN_GRACE_S)."""
        self.settings, self.port, self.workers = settings, free_port(), workers
        self.env = (
            {
                "GAITLAB_JOB_KIND_MODULES": "queue_kinds",  # tests/queue_kinds.py
                "PYTHONPATH": os.pathsep.join((str(REPO), str(REPO / "tests"))),
            }
            if test_kinds
            else {}
        )
        self.env.update(env)
        self.api_processes = api_processes
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc = None

    def start(self):
        self.log = open(self.settings.data_dir.parent / f"serve-{self.port}.log", "ab")  # noqa: SIM115 — closed in stop()
        self.proc = subprocess.Popen(
            [
                *GAITLAB,
                "serve",
                "--port",
                str(self.port),
                "--workers",
                str(self.workers),
                "--api-processes",
                str(self.api_processes),
            ],
            env=service_env(self.settings, **self.env),
            cwd=REPO,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        wait_until(self._healthy, 60, "the server to answer /health", interval_s=0.1)
        return self

    def _healthy(self):
        if self.proc.poll() is not None:
            raise AssertionError(
                f"gaitlab serve exited with {self.proc.returncode}: " + self.log_text()[-2000:]
            )
        try:
            return httpx.get(self.url + "/health", timeout=2).status_code == 200
        except httpx.HTTPError:
            return False

    def log_text(self) -> str:
        path = self.settings.data_dir.parent / f"serve-{self.port}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def stop(self):
        if self.proc is not None:
            stop(self.proc, 40)
            self.log.close()


def add_subject_with_queued_trial(session) -> tuple[Subject, Trial]:
    """(Subject S1, its queued walking Trial) added and flushed in `session` (job tests)."""
    subject = Subject(code="S1", height_m=1.7, mass_kg=70.0, document={"id": "S1"})
    session.add(subject)
    session.flush()
    trial = Trial(
        subject_id=subject.id,
        sha256="a" * 64,
        kind="walk",
        file_name="t.c3d",
        size_bytes=1,
        file_format="c3d",
        state=TrialState.queued,
    )
    session.add(trial)
    session.flush()
    return subject, trial
