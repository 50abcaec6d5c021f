"""The database: URL resolution, engines, transactions, and the revision its schema is at.

URL (``resolve_url``): the explicit argument, else the environment variable
``EXOGAIT_DATABASE_URL``, else the SQLite file ``~/.local/share/exogait/exogait.sqlite3``
(its directory is created). A value without ``://`` is a path to a SQLite file. Only SQLite
files and PostgreSQL are supported; ``postgresql://`` and ``postgres://`` mean psycopg 3.
The directory of a SQLite file given by the argument or the variable must exist: creating it
would turn a mistyped path into a new, empty database.

SQLite connections run in WAL mode with ``foreign_keys=ON``, ``synchronous=FULL`` and a 30 s
busy timeout; write transactions start with ``BEGIN IMMEDIATE`` so that concurrent writers wait
for each other instead of failing. PostgreSQL writes that read before they write lock the
rows they change (``SELECT ... FOR UPDATE``).

Giving a database the schema and upgrading it: ``schema.py``.
"""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import quote

from sqlalchemy import Connection, Engine, create_engine, event, inspect, text
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import ProgrammingError
from sqlalchemy.orm import Session, sessionmaker

from exogait.sessions.errors import DatabaseGone, Invalid

ENV_VAR = "EXOGAIT_DATABASE_URL"
DEFAULT_SQLITE_PATH = Path("~/.local/share/exogait/exogait.sqlite3")
"""The embedded default database, under the user's home (``~`` is expanded when used)."""

REVISIONS = ("0001", "0002", "0003", "0004")
"""The revisions in ``migrations/versions``, oldest first (a test holds them to Alembic's own
history): ``migrate`` judges a database's revision without loading Alembic, a third of a
second of every command that opens the database."""
HEAD_REVISION = REVISIONS[-1]
SQLITE_BUSY_TIMEOUT_S = 30.0
PG_CONNECT_ARGS = {"connect_timeout": 10, "keepalives": 1, "keepalives_idle": 30,
                   "keepalives_interval": 10, "keepalives_count": 3,
                   "tcp_user_timeout": 60_000}  # fmt: skip
"""libpq's settings for every PostgreSQL connection, unless its URL gives its own: a
connection attempt (the database's answer included) gives up after 10 s, and a database host
that died is noticed after about a minute, instead of the system's two hours (keepalives, on
an idle connection) or fifteen minutes (``tcp_user_timeout``, ms: data sent and never
acknowledged): a request then fails, and says so, where it would hang."""
PRIVATE_DIR_MODE = 0o700
PRIVATE_FILE_MODE = 0o600
"""A SQLite database this module creates, and the default one's directory: the owner's
alone (patients' data). SQLite gives its -wal and -shm files the database file's mode."""
WRITE_OPTION = "exogait_write"
UNDEFINED_TABLE = "42P01"
"""PostgreSQL's SQLSTATE for a table that does not exist."""


def resolve_url(url: str | None = None) -> str:
    """The database URL to use (module docstring), normalised; raises ``Invalid`` if unusable."""
    if url is None:
        if ENV_VAR in os.environ:
            env = os.environ[ENV_VAR].strip()
            # Set but empty is what an unset ${VAR} in a compose file or an empty line of a
            # service's environment file gives: never the default file in its place, which a
            # container would lose.
            if not env:
                raise Invalid(
                    f"{ENV_VAR} is set but empty: give a database URL, or unset it for the "
                    f"default SQLite file {DEFAULT_SQLITE_PATH}"
                )
            return _normalise(env, source=ENV_VAR)
        path = DEFAULT_SQLITE_PATH.expanduser()
        path.parent.mkdir(mode=PRIVATE_DIR_MODE, parents=True, exist_ok=True)
        return URL.create("sqlite", database=str(path)).render_as_string(hide_password=False)
    if not isinstance(url, str) or not url.strip():
        raise Invalid(f"database url must be a non-empty string, got {url!r}")
    return _normalise(url.strip(), source="database url")


def _normalise(raw: str, *, source: str) -> str:
    if "://" not in raw:  # a path to a SQLite file
        path = _sqlite_file(Path(raw).expanduser().resolve(), source)
        return URL.create("sqlite", database=str(path)).render_as_string(hide_password=False)
    if raw.startswith("postgres://"):
        raw = "postgresql://" + raw.removeprefix("postgres://")
    try:
        parsed = make_url(raw)
    except ValueError as exc:  # (ArgumentError is one too)
        why = "its port is not a number" if "int()" in str(exc) else str(exc).splitlines()[0]
        raise Invalid(f"{source} is not a valid database URL: {why}") from None
    if parsed.port is not None and not 0 < parsed.port < 65536:
        raise Invalid(f"{source}: the port must be in 1-65535, got {parsed.port}")
    backend, _, driver = parsed.drivername.partition("+")
    if backend == "postgresql":
        if driver not in ("", "psycopg"):
            raise Invalid(f"{source}: PostgreSQL is used through psycopg 3, not {driver!r}")
        if not parsed.database:  # psycopg would connect to the user's own database instead
            raise Invalid(
                f"{source}: name the database in the URL (postgresql://USER@HOST:PORT/DATABASE)"
            )
        parsed = parsed.set(drivername="postgresql+psycopg")
    elif backend == "sqlite":
        if driver not in ("", "pysqlite"):
            raise Invalid(f"{source}: SQLite is used through pysqlite, not {driver!r}")
        if parsed.database in (None, "", ":memory:") or parsed.query.get("mode") == "memory":
            raise Invalid(f"{source}: an in-memory SQLite database would lose every write")
        # Resolved, links too: the server lock beside the file must be one per real file.
        path = Path(parsed.database).expanduser().resolve()
        parsed = parsed.set(drivername="sqlite", database=str(_sqlite_file(path, source)))
    else:
        raise Invalid(f"{source}: only sqlite and postgresql are supported, got {backend!r}")
    return parsed.render_as_string(hide_password=False)


def _sqlite_file(path: Path, source: str) -> Path:
    """``path``, if its directory exists; SQLite creates the file, never the directory."""
    if not path.parent.is_dir():
        raise Invalid(f"{source}: the directory {path.parent} of the SQLite file does not exist")
    return path


def make_engine(url: str | None = None, *, create_file: bool = True) -> Engine:
    """An engine for ``resolve_url(url)`` with this module's connection settings; for SQLite
    without ``create_file``, its connections open an existing file only (``mode=rw``)."""
    resolved = make_url(resolve_url(url))
    if resolved.get_backend_name() == "sqlite":
        if create_file:
            _create_private(Path(str(resolved.database)))
            engine = create_engine(
                resolved, connect_args={"timeout": SQLITE_BUSY_TIMEOUT_S}, hide_parameters=True
            )
        else:
            uri = f"file:{quote(str(resolved.database))}?mode=rw"
            engine = create_engine(
                resolved,
                creator=lambda: sqlite3.connect(
                    uri, uri=True, timeout=SQLITE_BUSY_TIMEOUT_S, check_same_thread=False
                ),
                hide_parameters=True,  # errors and logs show no values (a token's hash, say)
            )
        _configure_sqlite(engine)
        return engine
    return create_engine(
        resolved, pool_pre_ping=True, hide_parameters=True, connect_args=pg_connect_args(resolved)
    )


def pg_connect_args(url: URL) -> dict[str, Any]:
    """``PG_CONNECT_ARGS`` but those the URL sets (``?connect_timeout=30``): SQLAlchemy lets
    ``connect_args`` override the URL's, and the administrator's choice must win."""
    return {name: value for name, value in PG_CONNECT_ARGS.items() if name not in url.query}


def _create_private(path: Path) -> None:
    """An empty file (SQLite makes a database of it) readable by its owner alone, unless the
    file exists: SQLite would create it with the umask's mode, usually readable by all."""
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, PRIVATE_FILE_MODE))
    except FileExistsError:
        pass
    except OSError as exc:
        raise Invalid(f"cannot create the SQLite file {path}: {exc.strerror}") from None


def _configure_sqlite(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy's "begin" event below emit BEGIN itself (pysqlite's own transaction
        # handling would start deferred transactions at the first write, too late to wait).
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        try:
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA synchronous=FULL")
            cursor.execute(f"PRAGMA busy_timeout={int(SQLITE_BUSY_TIMEOUT_S * 1000)}")
        finally:
            cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Connection) -> None:
        write = connection.get_execution_options().get(WRITE_OPTION, False)
        connection.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")


class Database:
    """An engine and its sessions. Thread-safe: each call of ``read``/``write`` has its own.

    A SQLite database must exist (``open_database`` creates it): its file is watched, and
    once it is deleted or replaced every read and write raises ``DatabaseGone`` rather than
    go on in the vanished file, and no connection makes a new, empty one in its place."""

    def __init__(self, url: str | None = None) -> None:
        self.url = resolve_url(url)
        parsed = make_url(self.url)
        self._file: str | None = None
        self._file_id: tuple[int, int] | None = None
        if parsed.get_backend_name() == "sqlite":
            self._file = str(parsed.database)
            self._file_id = self._identity()
            if self._file_id is None:
                raise Invalid(f"database url: the SQLite file {self._file} does not exist")
        self.engine = make_engine(self.url, create_file=False)
        self._sessions = sessionmaker(self.engine, expire_on_commit=False)

    def _identity(self) -> tuple[int, int] | None:
        try:
            st = os.stat(self._file)  # type: ignore[arg-type]
        except FileNotFoundError:
            return None
        return st.st_dev, st.st_ino

    def _check_file(self) -> None:
        if self._file is not None and self._identity() != self._file_id:
            raise DatabaseGone(
                f"the database file {self._file} was deleted or replaced while it was open: "
                f"stop the server, remove {self._file}-wal and -shm if there (they belong to "
                "the file that went), restore the database, then start the server",
                "the database file was deleted or replaced while the server ran: an "
                "administrator must restore it and restart the server",
            )

    @property
    def dialect(self) -> str:
        """``"sqlite"`` or ``"postgresql"``."""
        return self.engine.dialect.name

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A transaction for reading; closed (rolled back) at the end, rows stay loaded."""
        self._check_file()
        with self._schema_kept(), self._sessions() as session:
            yield session

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A write transaction, committed when the block ends without an exception."""
        self._check_file()
        with self._schema_kept(), self._sessions() as session, session.begin():
            session.connection(execution_options={WRITE_OPTION: True})
            yield session

    @contextmanager
    def _schema_kept(self) -> Iterator[None]:
        """``DatabaseGone`` in place of a missing table (PostgreSQL's undefined_table, 42P01),
        if the schema went: the database was dropped and made anew under the server."""
        try:
            yield
        except ProgrammingError as exc:
            if getattr(exc.orig, "sqlstate", None) == UNDEFINED_TABLE:
                self.ping()  # raises DatabaseGone if so, saying what the database holds
            raise

    def ping(self) -> None:
        """Ask the database for its schema's revision: raises as any read would if it cannot
        answer, and ``DatabaseGone`` if it holds no schema of this version (dropped and made
        anew, or upgraded by a newer exogait under this server)."""
        with self.read() as session:
            revision = read_revision(session.connection())
        if revision != HEAD_REVISION:
            raise DatabaseGone(
                f"the database holds {'no' if revision is None else f'revision {revision} of the'}"
                f" schema, not this server's {HEAD_REVISION}: restore it, then restart the server",
                "the database holds no schema of this server's version: an administrator must "
                "restore it and restart the server",
            )

    def close(self) -> None:
        """Close every pooled connection."""
        self.engine.dispose()

    def __enter__(self) -> Database:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Database({make_url(self.url)!r})"


def read_revision(where: Engine | Connection) -> str | None:
    """The revision the database is at, read without Alembic (None: no schema yet)."""
    if isinstance(where, Engine):
        with where.connect() as connection:
            return read_revision(connection)
    if not inspect(where).has_table("alembic_version"):
        return None
    return where.scalar(text("SELECT version_num FROM alembic_version"))
