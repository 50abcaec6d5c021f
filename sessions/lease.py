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

The operating system frees the file lock when the process dies, however it dies; PostgreSQL
frees the advisory lock when the session ends (for a host that died, when TCP keepalives
notice: ``PG_SERVER_KEEPALIVES``).
"""

from __future__ import annotations

import fcntl
import logging
import os
import threading
from collections.abc import Callable
from pathlib import Path

from sqlalchemy import Connection, create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import DBAPIError
from sqlalchemy.pool import NullPool

from exogait.sessions.db import pg_connect_args, resolve_url
from exogait.sessions.errors import Conflict, Invalid

log = logging.getLogger("exogait.lease")

_PG_SERVER_LOCK = 0x65786F73  # "exos"; the second key is the schema's hash
TAKEN = "another exogait server is serving this database ({where}); stop it first"
PG_SERVER_KEEPALIVES = {"tcp_keepalives_idle": 30, "tcp_keepalives_interval": 10,
                        "tcp_keepalives_count": 3}  # fmt: skip
"""PostgreSQL's own TCP keepalives (s) for the lease's session: they, not the client's, make it
end the session of a server whose host died, freeing the lease after about a minute instead
of the system's two hours. Set on the session (``SET``), not as a startup option, which a
connection pooler may refuse."""
PG_CHECK_S = 10.0
"""How often a PostgreSQL lease checks that its session is alive."""


class ServerLease:
    """Held from creation to ``release``; ``Conflict`` if another server holds it.

    On PostgreSQL the session holding the lock can end under the server (a restart of the
    database, ``pg_terminate_backend``, an idle timeout). A thread checks it every
    ``PG_CHECK_S`` and takes the lock again on a new session; if another server took it in
    between, ``on_lost(message)`` is called once (the server then stops taking jobs).
    """

    def __init__(
        self, url: str | None = None, on_lost: Callable[[str], None] | None = None
    ) -> None:
        self.url = resolve_url(url)
        self.on_lost = on_lost
        self._fd: int | None = None
        self._connection: Connection | None = None
        self._guard = threading.Lock()
        self._released = threading.Event()
        parsed = make_url(self.url)
        if parsed.get_backend_name() == "sqlite":
            self._acquire_file(Path(f"{parsed.database}-server.lock"))
        else:
            self._connection = self._acquire_postgres()
            threading.Thread(target=self._watch, name="exogait-lease", daemon=True).start()

    def _acquire_file(self, path: Path) -> None:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError as exc:
            raise Invalid(f"cannot create the server lock {path}: {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise Conflict(TAKEN.format(where=path)) from None
        self._fd = fd

    def _acquire_postgres(self) -> Connection:
        url = make_url(self.url)
        engine = create_engine(url, poolclass=NullPool, connect_args=pg_connect_args(url))
        try:
            connection = engine.connect().execution_options(isolation_level="AUTOCOMMIT")
            for name, value in PG_SERVER_KEEPALIVES.items():
                connection.execute(text(f"SET {name} = {int(value)}"))
            schema = connection.scalar(text("SELECT current_schema()"))
            taken = not connection.scalar(
                text("SELECT pg_try_advisory_lock(:key, hashtext(current_schema()))"),
                {"key": _PG_SERVER_LOCK},
            )
        except BaseException:  # (closing the engine closes its connection: no pool)
            engine.dispose()
            raise
        if taken:
            connection.close()
            engine.dispose()
            raise Conflict(TAKEN.format(where=f"schema {schema} of {url.render_as_string()}"))
        return connection

    def _watch(self) -> None:
        while not self._released.wait(PG_CHECK_S):
            with self._guard:
                if self._released.is_set():
                    return
                if self._connection is not None:
                    try:
                        self._connection.scalar(text("SELECT 1"))
                        continue
                    except DBAPIError:
                        log.warning("the database lease's session ended; taking it again")
                        _close(self._connection)
                        self._connection = None
                try:
                    self._connection = self._acquire_postgres()
                except Conflict as exc:
                    lost = f"this server lost its database lease: {exc}"
                except DBAPIError:
                    continue  # the database is down: no other server can take it either
                else:
                    log.warning("the database lease is held again")
                    continue
            log.error(lost)
            if self.on_lost is not None:
                self.on_lost(lost)
            return

    def release(self) -> None:
        """Let another server take the database (idempotent)."""
        self._released.set()
        with self._guard:
            if self._fd is not None:
                fd, self._fd = self._fd, None
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
            if self._connection is not None:
                connection, self._connection = self._connection, None
                _close(connection)  # ends the session, and with it the advisory lock

    def __enter__(self) -> ServerLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _close(connection: Connection) -> None:
    engine = connection.engine
    try:
        connection.close()
    except DBAPIError:
        pass  # the session is gone already
    finally:
        engine.dispose()
