"""What the workers and GET /health treat as an outage, to wait out rather than fail a job on:
the database unreachable, the data directory's disk full (light: /health imports it without the
workers' pipeline).

    is_outage(error) -> 'database' | 'disk' | None
    disk_free_ok(settings) -> (enough free space, free bytes)
"""

from __future__ import annotations

import errno
import shutil
from pathlib import Path

from sqlalchemy.exc import DBAPIError, InterfaceError, OperationalError

from gaitlab.app.core.config import Settings

DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS})


def is_outage(error: BaseException) -> str | None:
    """'database' / 'disk' when `error` is the database being unreachable or the disk being
    full (wait and retry), else None (a bug: let it raise)."""
    if isinstance(error, (OperationalError, InterfaceError)) or (
        isinstance(error, DBAPIError) and error.connection_invalidated
    ):
        return "database"
    if isinstance(error, OSError) and error.errno in DISK_ERRNOS:
        return "disk"
    return None


def disk_free_ok(settings: Settings) -> tuple[bool, int]:
    """(enough free space, free bytes) on the data directory's file system."""
    folder = Path(settings.data_dir).resolve()
    while not folder.exists() and folder != folder.parent:  # not created yet: its disk
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    return free >= settings.min_free_mb * 1024 * 1024, free
