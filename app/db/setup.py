"""What every service command does first: the data directory (0700) and a migrated database
(a SQLite file 0600)."""

from __future__ import annotations

import os
from pathlib import Path

from sqlalchemy.exc import OperationalError

from gaitlab.app.core.config import Settings, prepare_data_dir
from gaitlab.app.db.engine import Database
from gaitlab.app.db.migrate import upgrade_to_head
from gaitlab.pipeline.errors import GaitlabError


def open_database(settings: Settings) -> Database:
    """Create the data dir, bring the database to the newest schema, return it."""
    prepare_data_dir(settings)
    try:
        upgrade_to_head(settings.url)
    except OperationalError as error:
        where = settings.url.split("@")[-1]
        raise GaitlabError(
            f"cannot open the database at {where}: {error.orig}; check "
            "DATABASE_URL and that the server is running"
        ) from None
    _private_sqlite_files(settings)
    return Database(settings.url)


def _private_sqlite_files(settings: Settings) -> None:
    """The SQLite file and its -wal/-shm companions 0600 (SQLite gives the companions the main
    file's mode): the database holds patient data."""
    url = settings.url
    if not url.startswith("sqlite:///"):
        return
    main = Path(url.removeprefix("sqlite:///"))
    for path in (main, main.with_name(main.name + "-wal"), main.with_name(main.name + "-shm")):
        if path.exists():
            os.chmod(path, 0o600)
