"""`gaitlab token` and `gaitlab worker` as commands: a token printed once works and is stored
hashed; listing never shows secrets; revocation; usage errors are one `gaitlab: error:` line."""

from __future__ import annotations

import subprocess
import sys

from gaitlab.app.core.security import principal_from_token
from gaitlab.app.db.setup import open_database

from svc_helpers import GAITLAB, REPO, fast_settings, service_env


def gaitlab(settings, *args, timeout=120):
    return subprocess.run(
        [*GAITLAB, *args],
        env=service_env(settings),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_token_create_list_revoke(tmp_path):
    settings = fast_settings(tmp_path / "data", f"sqlite:///{tmp_path / 'db.sqlite3'}")
    created = gaitlab(settings, "token", "create", "--role", "uploader", "--name", "lab PC")
    assert created.returncode == 0, created.stderr
    secret = created.stdout.strip()
    assert secret.startswith("glt_") and len(secret) > 40
    db = open_database(settings)
    with db.read() as session:
        principal = principal_from_token(session, secret)
    assert principal.role.value == "uploader" and principal.name == "lab PC"
    listing = gaitlab(settings, "token", "list")
    assert "uploader" in listing.stdout and secret not in listing.stdout
    revoked = gaitlab(settings, "token", "revoke", str(principal.token_id))
    assert revoked.returncode == 0
    with db.read() as session:
        assert principal_from_token(session, secret) is None
    db.dispose()
    again = gaitlab(settings, "token", "revoke", str(principal.token_id))
    assert again.returncode == 2 and again.stderr.startswith("gaitlab: error: no active token")


def test_usage_errors_are_one_line(tmp_path):
    settings = fast_settings(tmp_path / "data", f"sqlite:///{tmp_path / 'db.sqlite3'}")
    bad_role = gaitlab(settings, "token", "create", "--role", "superuser")
    assert bad_role.returncode == 2 and "gaitlab: error:" in bad_role.stderr
    bad_db = subprocess.run(
        [*GAITLAB, "worker"],
        env=service_env(settings, DATABASE_URL="postgresql+psycopg://nobody@127.0.0.1:1/none"),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert bad_db.returncode == 2
    assert bad_db.stderr.startswith("gaitlab: error: cannot open the database")
    assert "Traceback" not in bad_db.stderr


def test_serve_with_an_http_parser_that_is_not_installed_is_an_error(tmp_path):
    """`--http httptools` without httptools is an error before any start-up work (it served h11
    while saying httptools)."""
    settings = fast_settings(tmp_path / "data", f"sqlite:///{tmp_path / 'db.sqlite3'}")
    without_httptools = (
        "import sys; sys.modules['httptools'] = None; from gaitlab.app.cli.main import main; "
        "sys.exit(main(['serve', '--workers', '0', '--port', '1', '--http', 'httptools']))"
    )
    done = subprocess.run(
        [sys.executable, "-c", without_httptools],
        env=service_env(settings),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("gaitlab: error: --http httptools: httptools is not installed")
    assert not (tmp_path / "db.sqlite3").exists()  # nothing was started
