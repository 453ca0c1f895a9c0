"""What every service command does first: the data directory (0700) and a migrated database."""
from __future__ import annotations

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
        raise GaitlabError(f"cannot open the database at {where}: {error.orig}; check "
                           "DATABASE_URL and that the server is running") from None
    return Database(settings.url)
