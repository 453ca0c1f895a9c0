"""Engines and sessions. SQLite: WAL journal, foreign keys on, a busy timeout (several worker
processes write the same file), a pool as large as the API's thread pool (40 threads: a smaller
pool opens and closes a connection, with its pragmas, per request under load). PostgreSQL:
`postgresql+psycopg://`, pre-ping for long-lived workers.

`Database.change_stamp()` (SQLite): a number that changes whenever any connection of any process
has committed a change to the database since the last call — SQLite's `PRAGMA data_version`,
read on one connection kept for it, a few microseconds without a table read (the report routes
serve cached bytes while it has not changed). None on PostgreSQL, which has no such counter.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from sqlalchemy import Connection, Engine, create_engine, event
from sqlalchemy.engine.interfaces import DBAPIConnection
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 30_000
SQLITE_POOL_SIZE = 40  # anyio's default thread limit: one connection per thread that may want one
WRITE_OPTION = "gaitlab_write"


def normalise_url(url: str) -> str:
    """`postgres://` and `postgresql://` → the psycopg 3 driver SQLAlchemy needs."""
    for prefix in ("postgres://", "postgresql://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url


def is_sqlite(engine_or_url: Engine | str) -> bool:
    url = engine_or_url if isinstance(engine_or_url, str) else str(engine_or_url.url)
    return url.startswith("sqlite")


def _sqlite_pragmas(dbapi_connection: DBAPIConnection, _record: object) -> None:
    # Take over transaction control from the sqlite3 module so BEGIN IMMEDIATE works (below).
    dbapi_connection.isolation_level = None
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def _sqlite_begin(connection: Connection) -> None:
    # Writers (sessions from `Database.write`) take the write lock at BEGIN, so a read-then-write
    # never fails with SQLITE_BUSY half-way; readers in WAL mode are not blocked by writers.
    immediate = connection.get_execution_options().get(WRITE_OPTION, False)
    connection.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")


def make_engine(url: str) -> Engine:
    url = normalise_url(url)
    if is_sqlite(url):
        engine = create_engine(
            url,
            connect_args={"timeout": SQLITE_BUSY_TIMEOUT_MS / 1000, "check_same_thread": False},
            pool_size=SQLITE_POOL_SIZE,
            max_overflow=SQLITE_POOL_SIZE,
        )
        event.listen(engine, "connect", _sqlite_pragmas)
        event.listen(engine, "begin", _sqlite_begin)
        return engine
    return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20)


class Database:
    """One engine and its kinds of session: `read()`, `snapshot()` (a read with one consistent
    view) and `write()` (context managers; `write` commits on success, all roll back on error)."""

    def __init__(self, url: str):
        self.url = normalise_url(url)
        self.engine = make_engine(self.url)
        self.sqlite = is_sqlite(self.url)
        self._read = sessionmaker(self.engine, expire_on_commit=False)
        self._write = sessionmaker(
            self.engine.execution_options(**{WRITE_OPTION: True}), expire_on_commit=False
        )
        self._stamp_lock = threading.Lock()
        self._stamp_connection: DBAPIConnection | None = None
        # SQLite's read transactions in WAL mode see one snapshot already; PostgreSQL's default
        # (READ COMMITTED) gives each statement a fresh one.
        self._snapshot = (
            self._read
            if self.sqlite
            else sessionmaker(
                self.engine.execution_options(isolation_level="REPEATABLE READ"), expire_on_commit=False
            )
        )

    @contextmanager
    def read(self) -> Iterator[Session]:
        with self._read() as session:
            yield session

    @contextmanager
    def snapshot(self) -> Iterator[Session]:
        """A read session whose statements all see the database as of its first one (for a
        document and the version it is cached under)."""
        with self._snapshot() as session:
            yield session

    @contextmanager
    def write(self) -> Iterator[Session]:
        with self._write() as session, session.begin():
            yield session

    def change_stamp(self) -> int | None:
        """SQLite: `PRAGMA data_version` on this Database's own connection (opened on first use):
        it differs from the previous call's value when another connection, in this process or any
        other, has committed since. Read it *before* a snapshot whose result is kept under it.
        None on PostgreSQL."""
        if not self.sqlite:
            return None
        with self._stamp_lock:
            if self._stamp_connection is None:
                pooled = self.engine.raw_connection()  # with the pragmas (autocommit: no snapshot held)
                pooled.detach()
                self._stamp_connection = pooled.dbapi_connection
            assert self._stamp_connection is not None  # a checked-out connection has its DBAPI one
            cursor = self._stamp_connection.cursor()
            cursor.execute("PRAGMA data_version")
            row = cursor.fetchone()
            cursor.close()
            assert row is not None  # the pragma always answers one row
            return int(row[0])

    def dispose(self) -> None:
        with self._stamp_lock:
            if self._stamp_connection is not None:
                self._stamp_connection.close()
                self._stamp_connection = None
        self.engine.dispose()
