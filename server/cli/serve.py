"""``exogait serve``: the REST API, its job runner and the live view, with the options a
container may set from its environment (``EXOGAIT_WORKERS``, ...).

Whatever can fail does so before the database is touched (a taken port), or before any job is
(another server on this database), as a one-line error that names the option or variable.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Annotated

import typer

from exogait.server.cli.common import check_workers, fail
from exogait.server.cli.db import DbOption, on_database, open_db
from exogait.sessions.stamp import VERSION

if TYPE_CHECKING:
    import socket

SERVE_ENV = {"workers": "EXOGAIT_WORKERS", "queue_size": "EXOGAIT_QUEUE_SIZE",
             "forwarded_allow_ips": "EXOGAIT_FORWARDED_ALLOW_IPS",
             "no_upgrade": "EXOGAIT_NO_UPGRADE"}  # fmt: skip
"""The ``serve`` options also read from the environment (a container's ``-e``), by parameter."""


def given_as(ctx: typer.Context, parameter: str, option: str) -> str:
    """``option``, or the environment variable its value came from: an error names what the
    administrator set."""
    source = ctx.get_parameter_source(parameter)
    return SERVE_ENV[parameter] if getattr(source, "name", "") == "ENVIRONMENT" else option


def check_proxies(value: str, option: str = "--forwarded-allow-ips") -> list[str]:
    """``--forwarded-allow-ips`` as uvicorn takes it: each an address, a network, or ``*``."""
    import ipaddress

    items = [item.strip() for item in value.split(",") if item.strip()]
    if not items:
        fail(f"{option}: give at least one address (the default is 127.0.0.1)")
    trusted: list[str] = []
    for item in items:
        try:
            if item == "*" or "/" not in item:
                trusted.append(item if item == "*" else str(ipaddress.ip_address(item)))
            else:  # uvicorn matches a network only as written strictly: 10.0.0.5/8 is 10.0.0.0/8
                trusted.append(str(ipaddress.ip_network(item, strict=False)))
        except ValueError:
            fail(f"{option}: {item!r} is not an IP address or network")
    return trusted


def check_live_port(live_port: int | None, port: int, no_live: bool) -> None:
    """--live-port: a live view to serve, a port, and not the REST API's."""
    if live_port is None:
        return
    if no_live:
        fail("--live-port: there is no live view with --no-live; give one or the other")
    if not 0 <= live_port < 65536:
        fail(f"--live-port must be in 0-65535, got {live_port}")
    if live_port == port:
        fail(f"--live-port: {live_port} is --port already; the live view needs its own")


def listen(host: str, port: int, live_port: int | None) -> list[socket.socket]:
    """The REST API's listening sockets, and --live-port tried (then let go for viser), each
    failure with its reason under the option at fault."""
    import errno
    import socket

    from exogait.server import serve as serving

    try:
        sockets = serving.listening_sockets(host, port)
    except socket.gaierror as exc:
        fail(f"--host: cannot resolve {host!r}: {exc.strerror}")
    except OSError as exc:
        # A taken port is the port's fault; an address this machine does not have, the host's.
        option = {errno.EADDRINUSE: "--port", errno.EADDRNOTAVAIL: "--host"}.get(
            exc.errno or 0, "--host/--port"
        )
        fail(f"{option}: cannot listen on {host}:{port}: {exc.strerror}")
    if live_port:  # viser would quietly take the next free port instead
        try:
            for sock in serving.listening_sockets("127.0.0.1", live_port):
                sock.close()
        except OSError as exc:
            close_all(sockets)
            fail(f"--live-port: cannot listen on 127.0.0.1:{live_port}: {exc.strerror}")
    return sockets


def close_all(sockets: list[socket.socket]) -> None:
    """Let the ports go: a refusal leaves none listening, even in a process that goes on (a
    test's)."""
    for sock in sockets:
        sock.close()


def serve(
    ctx: typer.Context,
    host: Annotated[str, typer.Option("--host", help="Address to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="Port of the REST API.")] = 8000,
    db: DbOption = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            envvar=SERVE_ENV["workers"],
            help="Worker processes for every simulation: episodes, gait cycles, landscapes "
            "and learning jobs (default: all cores).",
        ),
    ] = None,
    queue_size: Annotated[
        int,
        typer.Option(
            "--queue-size",
            envvar=SERVE_ENV["queue_size"],
            help="Learning jobs that may wait; more answer 429.",
        ),
    ] = 8,
    forwarded_allow_ips: Annotated[
        str,
        typer.Option(
            "--forwarded-allow-ips",
            envvar=SERVE_ENV["forwarded_allow_ips"],
            help="Comma-separated addresses or networks of the reverse proxies whose "
            "X-Forwarded-Proto and -For headers are trusted ('*': any). Name the TLS proxy "
            "so that the live view's sign-in cookie is marked Secure.",
        ),
    ] = "127.0.0.1",
    live_port: Annotated[
        int | None,
        typer.Option(
            "--live-port",
            help="Loopback port of the live view's viser server (default: any free port). "
            "Browsers reach the live view through /live/ on --port.",
        ),
    ] = None,
    no_live: Annotated[
        bool, typer.Option("--no-live", help="Serve the REST API without the live view.")
    ] = False,
    no_upgrade: Annotated[
        bool,
        typer.Option(
            "--no-upgrade",
            envvar=SERVE_ENV["no_upgrade"],
            help="Refuse a database whose schema is older, instead of upgrading it at start "
            "(where images update themselves: upgrade by hand, after a backup).",
        ),
    ] = False,
) -> None:
    """Start the REST API, its job runner and the live view.

    The database is SQLite by default (``--db`` or EXOGAIT_DATABASE_URL for another)."""
    from sqlalchemy.engine import make_url

    from exogait.server import serve as serving
    from exogait.server.app import create_app
    from exogait.sessions import users as user_store
    from exogait.sessions.db import HEAD_REVISION
    from exogait.sessions.lease import ServerLease
    from exogait.sessions.schema import schema_revision

    for variable in SERVE_ENV.values():  # (click takes an empty one for unset, silently)
        if variable in os.environ and not os.environ[variable].strip():
            fail(f"{variable} is set but empty: give a value, or unset it for the default")
    if not 0 < port < 65536:
        fail(f"--port must be in 1-65535, got {port}")
    proxies = check_proxies(
        forwarded_allow_ips, given_as(ctx, "forwarded_allow_ips", "--forwarded-allow-ips")
    )
    check_workers(workers, given_as(ctx, "workers", "--workers"))
    if queue_size < 1:
        fail(f"{given_as(ctx, 'queue_size', '--queue-size')} must be >= 1, got {queue_size}")
    check_live_port(live_port, port, no_live)
    sockets = listen(host, port, live_port)
    lease: ServerLease | None = None
    try:
        lease = on_database(db, lambda: ServerLease(db))
        before = on_database(db, lambda: schema_revision(db))
        database = open_db(db, upgrade=not no_upgrade)  # the lease held: no other server uses it
        no_users = on_database(db, lambda: not user_store.list_users(database))
    except BaseException:  # (fail() raises): a database that cannot be opened keeps no lock
        if lease is not None:
            lease.release()
        close_all(sockets)
        raise
    url = database.url
    database.close()
    shown = f"[{host}]" if ":" in host else host
    shown_url = make_url(url).render_as_string(hide_password=True)
    typer.echo(f"exogait {VERSION}: database {shown_url}")
    if before is None:  # said, for a database that should have held something (a wrong URL)
        typer.echo("database was empty: a new one, no users or patients yet")
    elif before != HEAD_REVISION:
        typer.echo(f"database schema upgraded from {before} to {HEAD_REVISION}")
    typer.echo(f"REST API     http://{shown}:{port}/api/v1")
    typer.echo(f"API docs     http://{shown}:{port}/docs")
    if not no_live:
        typer.echo(f"live view    http://{shown}:{port}/live/  (sign in with your API token)")
    if no_users:
        typer.echo("Create a user with: exogait users add NAME --role clinician")
    app = create_app(
        url,
        workers=workers,
        queue_size=queue_size,
        live_port=None if no_live else (live_port or 0),
        lease=lease,
    )
    serving.run(app, sockets, forwarded_allow_ips=proxies)
