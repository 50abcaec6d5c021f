"""``exogait goal``: the swing-ankle goal (g, h) of eq. (1)-(2), without a simulation."""

from __future__ import annotations

from typing import Annotated

import typer

from exogait.models import gait
from exogait.models.limits import Z_COM_RANGE_M
from exogait.server.cli.common import KT_LIMITS, check_kt, fail_on, json_text, within


def goal(
    k: Annotated[float, typer.Option(help=f"Gait parameter k of eq. (1), in {KT_LIMITS[0]}.")],
    t: Annotated[
        float, typer.Option(help=f"Gait parameter t of eq. (1), metres, in {KT_LIMITS[1]}.")
    ],
    z_com: Annotated[
        float,
        typer.Option(
            help=f"CoM height above the stance ankle, metres "
            f"({Z_COM_RANGE_M[0]}-{Z_COM_RANGE_M[1]})."
        ),
    ],
    slope: Annotated[float, typer.Option(help="Uphill slope, degrees (0-20).")] = 0.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Swing-ankle goal (g, h) from [k, t], CoM height and slope.

    Eq. (1)-(2), with k and t within the PI^2 limits, as for an episode.
    """
    check_kt(k, t)
    within("--z-com", z_com, *Z_COM_RANGE_M, note=" (metres, not centimetres)")
    try:
        result = gait.swing_goal(k, t, z_com, slope)
    except ValueError as exc:
        fail_on(exc)
    if as_json:
        typer.echo(json_text({"g_m": result.g_m, "h_m": result.h_m}))
    else:
        typer.echo(f"g = {result.g_m:.4f} m   h = {result.h_m:.4f} m")
