"""The schema: giving a database exogait's, upgrading it, and telling its revision.

``migrate(url)`` runs the Alembic migrations in ``migrations/`` to head, configured in code
(no alembic.ini); ``open_database(url)`` migrates and returns a :class:`Database`. An empty
database is always given the schema; one at an older revision is upgraded only when asked
(``upgrade=True``, what a server does at start), else ``SchemaOutdated``; one at a revision
this software does not know (made by a newer exogait) is never touched: ``SchemaNewer``.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, inspect, text
from sqlalchemy.engine import make_url

from exogait.sessions.db import (
    HEAD_REVISION,
    REVISIONS,
    WRITE_OPTION,
    Database,
    make_engine,
    read_revision,
    resolve_url,
)
from exogait.sessions.errors import Invalid

MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"
_PG_MIGRATION_LOCK = 0x65786F67  # "exog": one migration at a time per PostgreSQL database
_MIGRATING = threading.Lock()  # Alembic's context is process-global: one migration at a time


class SchemaOutdated(Invalid):
    """The database's schema is older than this software's and was not to be upgraded."""

    def __init__(self, revision: str) -> None:
        super().__init__(
            f"the database's schema is at revision {revision}, older than this exogait's "
            f"{HEAD_REVISION}: it needs an upgrade (back the database up first)"
        )
        self.revision = revision


class SchemaNewer(Invalid):
    """The database's schema is at a revision this software does not know: a newer one's."""

    def __init__(self, revision: str) -> None:
        super().__init__(
            f"the database's schema is at revision {revision}, which this exogait (schema "
            f"{HEAD_REVISION}) does not know: it was made by a newer exogait; use that one"
        )
        self.revision = revision


def alembic_config(connection: Connection | None = None) -> Any:
    """The Alembic configuration of the shipped migrations, built in code."""
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    if connection is not None:
        config.attributes["connection"] = connection
    return config


def migrate(url: str | None = None, *, upgrade: bool = True) -> str:
    """Bring the database at ``resolve_url(url)`` to the newest revision; return that URL.

    An empty database gets the schema. One at an older revision is upgraded if ``upgrade``,
    else ``SchemaOutdated``; one at an unknown revision raises ``SchemaNewer``. Idempotent,
    and safe when several processes (or threads) start at once: one migrates, the others
    wait, then find nothing to do.
    """
    resolved = resolve_url(url)
    engine = make_engine(resolved)
    try:
        revision = read_revision(engine)
        if revision == HEAD_REVISION:
            return resolved
        if revision is not None and revision not in REVISIONS:
            raise SchemaNewer(revision)
        if revision is not None and not upgrade:
            raise SchemaOutdated(revision)
        from alembic import command

        with _MIGRATING, engine.connect() as connection:
            connection = connection.execution_options(**{WRITE_OPTION: True})
            with connection.begin():
                if engine.dialect.name == "postgresql":
                    connection.execute(
                        text("SELECT pg_advisory_xact_lock(:key)"), {"key": _PG_MIGRATION_LOCK}
                    )
                # Read under the lock: another process may have just given it the schema.
                if read_revision(connection) is None:
                    _refuse_foreign_tables(connection)
                command.upgrade(alembic_config(connection), "head")
    finally:
        engine.dispose()
    return resolved


def _refuse_foreign_tables(connection: Connection) -> None:
    """``Invalid`` if a database without exogait's schema holds tables: another application's,
    or PostgreSQL's maintenance database ``postgres`` named by mistake. The schema is given to
    an empty database only, never mixed into another's."""
    tables = sorted(inspect(connection).get_table_names())
    if tables:
        shown = ", ".join(tables[:5]) + (f" and {len(tables) - 5} more" if len(tables) > 5 else "")
        raise Invalid(
            f"the database holds tables that are not exogait's ({shown}) and no exogait "
            "schema: give exogait an empty database of its own"
        )


def schema_revision(url: str | None = None) -> str | None:
    """The revision the database at ``resolve_url(url)`` is at (None: no schema yet, or no
    SQLite file: asking does not make one); ``Invalid`` if, without one, it holds another
    application's tables (``migrate`` would refuse it)."""
    resolved = make_url(resolve_url(url))
    if resolved.get_backend_name() == "sqlite" and not Path(str(resolved.database)).exists():
        return None
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            revision = read_revision(connection)
            if revision is None:
                _refuse_foreign_tables(connection)
            return revision
    finally:
        engine.dispose()


def current_revision(url: str | None = None) -> str | None:
    """The Alembic revision the database is at (None before the first migration)."""
    from alembic.runtime.migration import MigrationContext

    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            return MigrationContext.configure(connection).get_current_revision()
    finally:
        engine.dispose()


def head_revision() -> str:
    """The newest revision shipped in ``migrations/versions``."""
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    assert head is not None
    return head


def open_database(url: str | None = None, *, upgrade: bool = True) -> Database:
    """Migrate the database to head (``migrate``), then open it."""
    return Database(migrate(url, upgrade=upgrade))
