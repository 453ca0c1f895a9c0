"""Dockerfile and docker-compose.yml, checked without a Docker engine: parse them, check what a
hospital's IT expects (non-root user, healthcheck, loopback-only port, no default secrets, two
workers sharing the uploads volume), and run the commands of their steps where that means
something here: the image's CMD starts a server whose HEALTHCHECK command then succeeds; the
compose commands are valid `gaitlab` command lines; the COPY sources exist."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

import pytest

from gaitlab.app.cli.main import build_parser

from svc_helpers import REPO, fast_settings, free_port, service_env, stop, wait_until

yaml = pytest.importorskip("yaml", reason="PyYAML (test extra) is needed to read docker-compose.yml")


def dockerfile_steps() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) with line continuations joined and comments dropped."""
    steps, current = [], ""
    for line in (REPO / "Dockerfile").read_text().splitlines():
        if not current and (not line.strip() or line.lstrip().startswith("#")):
            continue
        current += line.rstrip("\\").strip() + " "
        if not line.rstrip().endswith("\\"):
            word, _, rest = current.strip().partition(" ")
            steps.append((word.upper(), rest.strip()))
            current = ""
    return steps


def _exec_form(args: str) -> list[str]:
    assert args.startswith("["), f"use the exec form (JSON array): {args}"
    return json.loads(args)


def test_dockerfile_shape():
    steps = dockerfile_steps()
    kinds = [k for k, _ in steps]
    assert kinds[0] == "FROM" and "HEALTHCHECK" in kinds and kinds[-1] == "CMD"
    users = [a for k, a in steps if k == "USER"]
    assert users and users[-1] not in ("root", "0"), "the image must not run as root"
    last_run = max(i for i, k in enumerate(kinds) if k == "RUN")
    assert kinds.index("USER") > last_run, "USER comes after the build steps"
    for args in (a for k, a in steps if k == "COPY"):
        *sources, _ = shlex.split(args)
        for source in sources:
            assert (REPO / source).exists(), f"COPY source {source} is missing"
    cmd = _exec_form(dict(steps)["CMD"])
    assert cmd[:2] == ["gaitlab", "serve"]
    assert cmd[cmd.index("--port") + 1] == dict(steps)["EXPOSE"]
    build_parser().parse_args(cmd[1:])


def test_dockerfile_run_steps_are_valid_shell():
    for kind, args in dockerfile_steps():
        if kind == "RUN":  # useradd/pip change the system: check their syntax, don't run them
            assert subprocess.run(["bash", "-n", "-c", args], check=False).returncode == 0, args


@pytest.mark.slow
def test_dockerfile_cmd_serves_and_healthcheck_passes(tmp_path):
    steps = dockerfile_steps()
    port = free_port()
    cmd = _exec_form(dict(steps)["CMD"])
    cmd = [sys.executable, "-m", "gaitlab.app", *cmd[1:]]
    cmd[cmd.index("--port") + 1] = str(port)
    cmd[cmd.index("--host") + 1] = "127.0.0.1"  # the container's 0.0.0.0, kept off this host's network
    health = _exec_form(dict(steps)["HEALTHCHECK"].split(" CMD ", 1)[1])
    health = [sys.executable if health[0] == "python" else health[0], *health[1:]]
    health[-1] = health[-1].replace("8000", str(port))
    settings = fast_settings(tmp_path / "data", f"sqlite:///{tmp_path / 'db.sqlite3'}")
    env = service_env(settings)
    server = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_until(
            lambda: subprocess.run(health, timeout=10, check=False).returncode == 0,
            60,
            "the HEALTHCHECK command to pass",
        )
        assert (settings.admin_token_path).exists()
    finally:
        stop(server)


def test_compose_file():
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    services = compose["services"]
    assert "postgres" in services and "api" in services
    workers = [s for s in services.values() if s.get("command", [None, None])[1:2] == ["worker"]]
    assert len(workers) == 2
    assert "uploads" in compose["volumes"]
    parser = build_parser()
    for name, service in services.items():
        if name == "postgres":
            assert "${POSTGRES_PASSWORD:?" in service["environment"]["POSTGRES_PASSWORD"]
            continue
        if name == "minio":  # the object store, only with --profile s3
            assert service["profiles"] == ["s3"] and ":latest" not in service["image"]
            assert all(v.endswith(":-}") for v in service["environment"].values()), "no default secret"
            assert not service.get("ports"), "reached by the containers only"
            continue
        assert service["command"][0] == "gaitlab"
        parser.parse_args(service["command"][1:])
        assert service["environment"]["DATABASE_URL"].startswith("postgresql+psycopg://")
        assert any(v.startswith("uploads:") for v in service["volumes"])
        assert service["environment"]["GAITLAB_DATA_DIR"] == "/data"
    for worker in workers:  # /health is 503 while jobs wait and no worker is alive
        assert "api" not in worker["depends_on"], "workers must not wait for a healthy api"
    assert services["api"]["environment"]["GAITLAB_STORAGE_URL"] == "${GAITLAB_STORAGE_URL:-}"
    for port in services["api"]["ports"]:
        assert str(port).startswith("127.0.0.1:"), "publish the API on loopback only"
