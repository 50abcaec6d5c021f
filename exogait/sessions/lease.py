"""One server per database: a lease a server holds for as long as it runs.

A starting server turns the jobs it finds queued or running into ``interrupted``
(``jobs.mark_interrupted_on_startup``), which is right only if no other server is running
them; the lease makes "one server per database" a rule rather than advice.

- SQLite file: an exclusive ``flock`` on a file beside the database (``<file>-server.lock``).
  Not on the database file itself: SQLite locks that file with POSIX record locks, and closing
  any other descriptor of it would drop them.
- PostgreSQL: a session-level advisory lock of the database's current schema (so that
  schemas of one database, as in the tests, are separate databases here too), on a connection
  the lease keeps open.

The operating system or PostgreSQL releases either one when the process dies, however it dies.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from sqlalchemy import Connection, create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.pool import NullPool

from exogait.sessions.db import resolve_url
from exogait.sessions.errors import Conflict

_PG_SERVER_LOCK = 0x65786F73  # "exos"; the second key is the schema's hash
TAKEN = "another exogait server is serving this database ({where}); stop it first"


class ServerLease:
    """Held from ``acquire`` to ``release``; ``Conflict`` if another server holds it."""

    def __init__(self, url: str | None = None) -> None:
        self.url = resolve_url(url)
        self._fd: int | None = None
        self._connection: Connection | None = None
        parsed = make_url(self.url)
        if parsed.get_backend_name() == "sqlite":
            self._acquire_file(Path(f"{parsed.database}-server.lock"))
        else:
            self._acquire_postgres()

    def _acquire_file(self, path: Path) -> None:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise Conflict(TAKEN.format(where=path)) from None
        self._fd = fd

    def _acquire_postgres(self) -> None:
        engine = create_engine(make_url(self.url), poolclass=NullPool)
        connection = engine.connect().execution_options(isolation_level="AUTOCOMMIT")
        schema = connection.scalar(text("SELECT current_schema()"))
        taken = not connection.scalar(
            text("SELECT pg_try_advisory_lock(:key, hashtext(current_schema()))"),
            {"key": _PG_SERVER_LOCK},
        )
        if taken:
            connection.close()
            engine.dispose()
            where = f"schema {schema} of {make_url(self.url).render_as_string()}"
            raise Conflict(TAKEN.format(where=where))
        self._connection = connection

    def release(self) -> None:
        """Let another server take the database (idempotent)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        if self._connection is not None:
            connection, self._connection = self._connection, None
            engine = connection.engine
            try:
                connection.close()  # ends the session, and with it the advisory lock
            finally:
                engine.dispose()

    def __enter__(self) -> ServerLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
