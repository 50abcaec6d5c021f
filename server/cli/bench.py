"""``exogait bench``: speed benchmarks, each against a baseline from the same run (the
measuring is ``exogait.server.bench``'s).

``bench episode`` and ``bench learn`` build their specs directly, not through the request
models of ``exogait.sessions.requests``: a benchmark times fixed settings (the science's
defaults, the paper's job), not a clinician's request.
"""

from __future__ import annotations

from typing import Annotated

import typer

from exogait.models.limits import CERTIFY_RUNS, MAX_EPISODE_STEPS, ROBUST_RUNS
from exogait.server.cli.common import (
    KT_LIMITS,
    SlopeOption,
    WorkersOption,
    check_workers,
    fail,
    fail_on,
    within,
)

app = typer.Typer(
    help="Speed benchmarks, each against a baseline from the same run.",
    no_args_is_help=True,
)


@app.command("episode")
def bench_episode(
    slope: SlopeOption = 12.0,
    steps: Annotated[
        int, typer.Option("--steps", help=f"Steps per episode, 1-{MAX_EPISODE_STEPS}.")
    ] = 10,
    repeats: Annotated[int, typer.Option("--repeats", help="Episodes to time.")] = 3,
) -> None:
    """Episode speed: real-time factor, and against raw mj_step.

    Simulated s per wall s, and the runner's steps/s against raw mj_step.
    """
    from exogait.models.episode import EpisodeSpec
    from exogait.server.bench.learning import bench_episode as run_bench

    if repeats < 1:
        fail("--repeats must be >= 1")
    within("--steps", steps, 1, MAX_EPISODE_STEPS)
    try:
        spec = EpisodeSpec(slope_deg=slope, n_steps=steps, record=False)
    except ValueError as exc:
        fail_on(exc)
    for line in run_bench(spec, repeats):
        typer.echo(line)


@app.command("learn")
def bench_learn(
    workers: WorkersOption = None,
    k0: Annotated[float, typer.Option("--k0", help=f"Starting k, in {KT_LIMITS[0]}.")] = 2.0,
    t0: Annotated[
        float, typer.Option("--t0", help=f"Starting t, metres, in {KT_LIMITS[1]}.")
    ] = 0.1,
    robust: Annotated[
        bool,
        typer.Option(
            "--robust",
            help=f"The robust job a request gets: {ROBUST_RUNS} perturbed runs per candidate "
            f"and a certification of {CERTIFY_RUNS} runs.",
        ),
    ] = False,
) -> None:
    """Wall time of the paper's learning job against its physics floor.

    Its parallel efficiency too. 20 updates x (5 + 1) episodes of N = 6 steps; with --robust
    each candidate is rated by perturbed runs and the result certified, as a job requested
    over REST, the CLI or the live view is.
    """
    from exogait.models.learning import LearnSpec
    from exogait.server.bench.learning import bench_learn as run_bench
    from exogait.sessions.runner import default_workers

    check_workers(workers)
    n = default_workers() if workers is None else workers
    try:
        extra = {"robust_runs": ROBUST_RUNS, "certify_runs": CERTIFY_RUNS} if robust else {}
        spec = LearnSpec(k0=k0, t0=t0, **extra)  # type: ignore[arg-type]
    except ValueError as exc:
        fail_on(exc)
    for line in run_bench(spec, n):
        typer.echo(line)


@app.command("web")
def bench_web(
    seconds: Annotated[float, typer.Option("--seconds", help="Length of each count.")] = 5.0,
    changes: Annotated[int, typer.Option("--changes", help="Slider changes timed.")] = 10,
    browsers: Annotated[int, typer.Option("--browsers", help="Browsers at once.")] = 5,
) -> None:
    """Live view: time to first frame, and pose updates per second.

    From a slider change to the first frame of the new motion, and pose updates/s to 1 and
    N browsers.
    """
    from exogait.server.bench.web import bench_web as run_bench

    if not 0 < seconds <= 600:
        fail("--seconds must be in (0, 600]")
    if not 1 <= changes <= 1000:
        fail("--changes must be in 1-1000")
    if not 1 <= browsers <= 20:
        fail("--browsers must be in 1-20")
    try:
        for line in run_bench(seconds, changes, browsers):
            typer.echo(line)
    except RuntimeError as exc:
        fail(str(exc))


@app.command("api")
def bench_api(
    seconds: Annotated[float, typer.Option("--seconds", help="Length of each phase.")] = 10.0,
    clients: Annotated[int, typer.Option("--clients", help="Concurrent episode clients.")] = 4,
) -> None:
    """API latency while a job runs, and episodes per second over HTTP."""
    from exogait.server.bench.learning import bench_api as run_bench

    if not 0 < seconds <= 600:
        fail("--seconds must be in (0, 600]")
    if clients < 1:
        fail("--clients must be >= 1")
    for line in run_bench(seconds, clients):
        typer.echo(line)
