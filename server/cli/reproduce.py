"""``exogait reproduce``: the paper's tables and figures, ours beside them, with a verdict
per claim (the work is ``exogait.server.reproduce``'s)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from exogait.server.cli.common import WorkersOption, check_workers, fail_on, interruptible


def reproduce(
    out: Annotated[
        Path, typer.Option("--out", help="Directory for report.md, the CSVs and the PNGs.")
    ] = Path("reproduction"),
    quick: Annotated[
        bool, typer.Option("--quick", help="Every table, smaller: under a minute.")
    ] = False,
    workers: WorkersOption = None,
) -> None:
    """Reproduce the paper's tables and figures, ours beside them.

    Table 2 / Fig. 6, Fig. 7, Table 3 and a cost landscape: CSVs, PNGs and report.md, with
    a verdict per claim computed from the CSVs.
    """
    from exogait.server.reproduce import reproduce as run_reproduce

    check_workers(workers)
    try:
        with interruptible(lambda: f"no report; {out} left as it was"):
            report = run_reproduce(
                out, quick=quick, workers=workers, progress=lambda m: typer.echo(m, err=True)
            )
    except ValueError as exc:
        fail_on(exc)
    for v in report.verdicts:
        typer.echo(f"claim {v.claim:<2} {v.verdict:<7} {v.statement}")
    typer.echo(f"wrote {report.report_path} in {report.elapsed_s:.0f} s")
