"""The ``exogait`` command line (Typer).

Commands print a one-line error and exit with code 2 on bad input; they never show a traceback.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from exogait import __version__
from exogait.models import gait

app = typer.Typer(
    name="exogait",
    help="Adaptive uphill gait for a crutch-assisted lower-limb exoskeleton.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def fail(message: str) -> None:
    """Print a one-line error and exit with the usage-error code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def version_callback(value: bool) -> None:
    if value:
        typer.echo(f"exogait {__version__}")
        raise typer.Exit()


@app.callback()
def root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=version_callback, is_eager=True, help="Show version."),
    ] = False,
) -> None:
    """Adaptive uphill gait for a crutch-assisted lower-limb exoskeleton."""


@app.command()
def goal(
    k: Annotated[float, typer.Option(help="Gait parameter k of eq. (1).")],
    t: Annotated[float, typer.Option(help="Gait parameter t of eq. (1), metres.")],
    z_com: Annotated[float, typer.Option(help="CoM height above the stance ankle, metres.")],
    slope: Annotated[float, typer.Option(help="Uphill slope, degrees (0-20).")] = 0.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Swing-ankle goal (g, h) from [k, t], the CoM height and the slope, eq. (1)-(2)."""
    try:
        result = gait.swing_goal(k, t, z_com, slope)
    except ValueError as exc:
        fail(str(exc).replace("z_com_m", "--z-com").replace("slope_deg", "--slope"))
    if as_json:
        typer.echo(json.dumps({"g_m": result.g_m, "h_m": result.h_m}))
    else:
        typer.echo(f"g = {result.g_m:.4f} m   h = {result.h_m:.4f} m")


def main() -> None:
    """Console-script entry point."""
    app()
