"""The ``exogait`` command line (Typer): the root app, a module per command or group of
commands, and ``main``, the console script.

Commands print a one-line error naming the option and exit with code 2 on bad input; they never
show a traceback (``exogait.server.cli.common``).
"""

from __future__ import annotations

from typing import Annotated

import typer

# The modules, not their commands: a command imported here would hide its module of the same
# name (exogait.server.cli.serve would be the function).
from exogait.server.cli import (
    bench,
    certify,
    db,
    episode,
    goal,
    learn,
    model,
    reproduce,
    serve,
    users,
)
from exogait.sessions.stamp import VERSION

app = typer.Typer(
    name="exogait",
    help="Adaptive uphill gait for a crutch-assisted lower-limb exoskeleton.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def version_callback(value: bool) -> None:
    """``--version``: print it and stop, before any command runs."""
    if value:
        typer.echo(f"exogait {VERSION}")
        raise typer.Exit()


@app.callback()
def root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=version_callback, is_eager=True, help="Show version."),
    ] = False,
) -> None:
    """Adaptive uphill gait for a crutch-assisted lower-limb exoskeleton."""


# `exogait --help` lists the commands in this order, then the groups in theirs.
app.command()(goal.goal)
app.command()(model.model)
app.command()(episode.episode)
app.command()(certify.certify)
app.command()(learn.learn)
app.command()(serve.serve)
app.command()(reproduce.reproduce)
app.add_typer(bench.app, name="bench")
app.add_typer(users.app, name="users")
app.add_typer(db.app, name="db")


def main() -> None:
    """Console-script entry point. Click's own usage errors (an unknown option, a value of the
    wrong type, a missing one) are one line and exit code 2, like every other error here."""
    import sys

    try:
        code = app(standalone_mode=False)
    except typer.TyperException as exc:  # Click's exceptions, under Typer's public name
        ctx = getattr(exc, "ctx", None)
        if exc.exit_code != 2 or type(exc).__name__ == "NoArgsIsHelpError":
            exc.show()  # as Click shows it (the help, for a command given no arguments)
        elif ctx is None:  # found by the parser before any command's context, e.g. "--k" last
            typer.echo(f"error: {exc.format_message()}", err=True)
        else:
            typer.echo(f"error: {exc.format_message()} (see {ctx.command_path} --help)", err=True)
        code = exc.exit_code
    except typer.Abort:
        typer.echo("aborted", err=True)
        code = 130
    sys.exit(code if isinstance(code, int) else 0)
