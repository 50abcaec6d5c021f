"""``exogait users``: clinician and admin accounts and their API tokens, made and revoked
by an administrator at the server's machine (no server needs to run)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Annotated

import typer

from exogait.server.cli.common import fail_on
from exogait.server.cli.db import DbOption, open_db

if TYPE_CHECKING:
    from exogait.sessions import Database

app = typer.Typer(help="Clinician and admin accounts and their API tokens.", no_args_is_help=True)

USER_OPTION_OF = {"name": "NAME", "role": "--role"}
"""Argument names of ``exogait.sessions.users`` and what the users commands call them."""

UserName = Annotated[str, typer.Argument(help="User name.")]


@contextmanager
def user_database(db: str | None) -> Iterator[Database]:
    """The database of a users command, closed at the end; a storage error is one line."""
    from exogait.sessions import SessionsError

    database = open_db(db)
    try:
        yield database
    except SessionsError as exc:
        fail_on(exc, USER_OPTION_OF)
    finally:
        database.close()


def utc_minute(when: datetime) -> str:
    """A time to the minute, in UTC: the administrator's machine may keep another zone."""
    return f"{when.astimezone(UTC):%Y-%m-%d %H:%M} UTC"


@app.command("add")
def users_add(
    name: UserName,
    role: Annotated[str, typer.Option("--role", help="clinician or admin.")] = "clinician",
    db: DbOption = None,
) -> None:
    """Create a user and print their API token once.

    Only the token's hash is stored: a lost token is replaced with `exogait users token NAME`.
    """
    from exogait.sessions import users as user_store

    with user_database(db) as database:
        user, token = user_store.create_user(database, name, role)
    typer.echo(f"created {user.role} {user.name!r}; API token (shown once, keep it safe):")
    typer.echo(token)


@app.command("token")
def users_token(name: UserName, db: DbOption = None) -> None:
    """Give a user a new API token, printed once.

    The old token stops working; a revoked user is enabled again with the new one.
    """
    from exogait.sessions import users as user_store

    with user_database(db) as database:
        # Read first only to say whether this re-enables the user: rotate_token does the same
        # either way, so a change in between could only make the message out of date.
        before = user_store.get_user_by_name(database, name)
        user, token = user_store.rotate_token(database, name)
    who, once = f"{user.role} {user.name!r}", "(shown once, keep it safe)"
    if before is not None and before.revoked_at is not None:
        since = utc_minute(before.revoked_at)
        typer.echo(f"re-enabled {who}, revoked since {since}; new API token {once}:")
    else:
        typer.echo(f"new API token of {who} {once}; the old one no longer works:")
    typer.echo(token)


@app.command("revoke")
def users_revoke(name: UserName, db: DbOption = None) -> None:
    """Revoke a user's API token: it stops working at once.

    Revoking a revoked user changes nothing and says so (exit code 0: the token is revoked).
    """
    from exogait.sessions import users as user_store

    with user_database(db) as database:
        before = user_store.get_user_by_name(database, name)
        user = user_store.revoke_token(database, name)  # keeps the first revocation's time
    if before is not None and before.revoked_at is not None:
        when = utc_minute(user.revoked_at)
        typer.echo(f"the token of {name!r} was already revoked, at {when}; nothing changed")
    else:
        typer.echo(f"revoked the token of {name!r}")


@app.command("list")
def users_list(db: DbOption = None) -> None:
    """List the users: name, role, and whether their token is revoked.

    Tokens are never shown (only their hashes are stored).
    """
    from exogait.sessions import users as user_store

    with user_database(db) as database:
        found = user_store.list_users(database)
    if not found:
        typer.echo("no users yet; create one with: exogait users add NAME --role clinician")
        return
    width = max(len("name"), *(len(u.name) for u in found))
    # The id is what the audit log and the REST API's records name a user by.
    typer.echo(f"{'id':>4}  {'name':<{width}}  {'role':<9}  token")
    for u in found:
        state = "active" if u.revoked_at is None else f"revoked {utc_minute(u.revoked_at)}"
        typer.echo(f"{u.id:>4}  {u.name:<{width}}  {u.role:<9}  {state}")
