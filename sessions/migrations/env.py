"""Alembic environment, configured in code by ``exogait.sessions.schema.alembic_config``.

``migrate()`` passes an open connection (inside its transaction) as
``config.attributes["connection"]``; without one (the ``alembic`` command line with
``-x url=...`` or ``sqlalchemy.url``) an engine is made with ``exogait.sessions.db``'s settings.
"""

from __future__ import annotations

from alembic import context
from sqlalchemy import Connection

from exogait.sessions.db import make_engine
from exogait.sessions.tables import Base

config = context.config
target_metadata = Base.metadata


def _run(connection: Connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _run(connection)
        return
    url = context.get_x_argument(as_dictionary=True).get("url") or config.get_main_option(
        "sqlalchemy.url"
    )
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            _run(conn)
            conn.commit()
    finally:
        engine.dispose()


if context.is_offline_mode():
    raise SystemExit("exogait migrations run online only (exogait.sessions.schema.migrate)")
run_migrations_online()
