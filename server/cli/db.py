"""The database of a command: ``--db``, its errors in one line, and ``exogait db`` (the
schema's revision, and upgrades)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated

import typer

from exogait.server.cli.common import T, fail

if TYPE_CHECKING:
    from exogait.sessions import Database

app = typer.Typer(help="The database's schema: its revision, and upgrades.", no_args_is_help=True)

DbOption = Annotated[
    str | None,
    typer.Option(
        "--db",
        help="Database URL or SQLite file, in an existing directory (default: "
        "$EXOGAIT_DATABASE_URL, else ~/.local/share/exogait/exogait.sqlite3).",
    ),
]


def on_database(db: str | None, action: Callable[[], T]) -> T:
    """``action()`` on the database ``db`` names; a bad URL, an unreachable server or a
    refusal of the storage layer is a one-line error."""
    from sqlalchemy.exc import DatabaseError

    from exogait.sessions import SessionsError
    from exogait.sessions.schema import SchemaOutdated

    # Without --db the URL came from EXOGAIT_DATABASE_URL (which the message names) or is the
    # default: blaming --db would send the user to an option they did not give.
    where = "--db: " if db is not None else ""
    try:
        return action()
    except SchemaOutdated as exc:  # only `serve` and `db upgrade` upgrade a schema
        fail(f"{where}{exc}; `exogait db upgrade` does it")
    except SessionsError as exc:
        fail(f"{where}{exc}")
    except DatabaseError as exc:  # unreachable, refused, or a file that is no database
        fail(f"{where}cannot open the database: {str(exc.orig).strip().splitlines()[0]}")


def open_db(db: str | None, upgrade: bool = False) -> Database:
    """The database, given the schema if it has none, and upgraded to this version's schema
    if ``upgrade`` (else an older schema is an error); ``on_database`` for the errors."""
    from exogait.sessions import open_database

    return on_database(db, lambda: open_database(db, upgrade=upgrade))


@app.command("status")
def db_status(db: DbOption = None) -> None:
    """Show the database's schema revision beside this exogait's.

    Exit code 0 when they are the same, 1 when the database needs `exogait db upgrade` (or
    has no schema yet), 3 when its schema is newer than this exogait's (2: an error).
    """
    from sqlalchemy.engine import make_url

    from exogait.sessions import resolve_url
    from exogait.sessions.db import HEAD_REVISION, REVISIONS
    from exogait.sessions.schema import schema_revision

    url = on_database(db, lambda: resolve_url(db))
    revision = on_database(db, lambda: schema_revision(url))
    typer.echo(f"database {make_url(url).render_as_string(hide_password=True)}")
    if revision == HEAD_REVISION:
        typer.echo(f"schema {revision}: up to date")
    elif revision is None:
        typer.echo(f"no schema yet: `exogait db upgrade` (or `serve`) gives it {HEAD_REVISION}")
        raise typer.Exit(1)
    elif revision in REVISIONS:
        typer.echo(f"schema {revision}, this exogait's is {HEAD_REVISION}: back the database "
                   "up, then `exogait db upgrade`")  # fmt: skip
        raise typer.Exit(1)
    else:
        typer.echo(f"schema {revision}, unknown to this exogait (schema {HEAD_REVISION}): made "
                   "by a newer exogait")  # fmt: skip
        raise typer.Exit(3)


@app.command("upgrade")
def db_upgrade(db: DbOption = None) -> None:
    """Upgrade the database's schema to this exogait's (no server runs).

    Back the database up first. Refused while a server serves the database (stop it first).
    `exogait serve` upgrades at start too; the other commands refuse an older schema.
    """
    from exogait.sessions.db import HEAD_REVISION
    from exogait.sessions.lease import ServerLease
    from exogait.sessions.schema import schema_revision

    before = on_database(db, lambda: schema_revision(db))
    lease = on_database(db, lambda: ServerLease(db))
    try:
        open_db(db, upgrade=True).close()
    finally:
        lease.release()
    if before == HEAD_REVISION:
        typer.echo(f"schema {HEAD_REVISION}: up to date, nothing to do")
    else:
        typer.echo(f"schema upgraded from {before or 'none'} to {HEAD_REVISION}")
