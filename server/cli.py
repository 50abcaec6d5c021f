"""The ``exogait`` command line (Typer).

Commands print a one-line error naming the option and exit with code 2 on bad input; they never
show a traceback.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, TypeVar

import typer

from exogait.models import gait
from exogait.models.cost import CostWeights
from exogait.models.jitter import MAX_RUNS, JitterCheck
from exogait.models.limits import (
    MAX_CRUTCH_JITTER_M,
    MAX_EPISODE_STEPS,
    MAX_FIXED_STEP_M,
    MAX_LAMBDA,
    MAX_SEED,
    MAX_SIGMA,
    MAX_UPDATES,
    MAX_WEIGHT,
    ROLLOUTS_RANGE,
    Z_COM_RANGE_M,
)
from exogait.models.patient import HEIGHT_RANGE_M, MASS_RANGE_KG, Patient, Terrain
from exogait.models.pi2 import DEFAULT_KT_HIGH, DEFAULT_KT_LOW
from exogait.server.outputs import replacing
from exogait.sessions.stamp import VERSION, science_stamp

if TYPE_CHECKING:  # the simulation (MuJoCo) is imported by the commands that run it
    from exogait.models.episode import EpisodeResult
    from exogait.models.learning import Learner
    from exogait.sessions import Database

T = TypeVar("T")

app = typer.Typer(
    name="exogait",
    help="Adaptive uphill gait for a crutch-assisted lower-limb exoskeleton.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
bench_app = typer.Typer(
    help="Speed benchmarks, each against a baseline from the same run.",
    no_args_is_help=True,
)
app.add_typer(bench_app, name="bench")

# Argument names of the science layer and the options that set them, for error messages.
OPTION_OF = {
    "k": "--k",
    "t": "--t",
    "z_com_m": "--z-com",
    "slope_deg": "--slope",
    "n_steps": "--steps",
    "fixed_step_m": "--fixed-step",
    "mass_kg": "--patient-mass",
    "height_m": "--patient-height",
    "seed": "--seed",
    "crutch_jitter_m": "--crutch-jitter",
    "jitter_m": "--crutch-jitter",
    "runs": "--runs",
    "first_seed": "--seed",
    "k0": "--k0",
    "t0": "--t0",
    "n_rollouts": "--rollouts",
    "n_updates": "--updates",
    "sigma": "--sigma",
    "lam": "--lambda",
    "workers": "--workers",
    "out_dir": "--out",
    "w1": "--weights",
    "w2": "--weights",
    "w3": "--weights",
    "weights": "--weights",
}


def fail(message: str) -> None:
    """Print a one-line error and exit with the usage-error code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


NAMED_WITH_OPTION = frozenset({"w1", "w2", "w3"})
"""Arguments named beside their option in an error, which sets more than one of them."""


def fail_on(exc: Exception, option_of: dict[str, str] = OPTION_OF) -> None:
    """Report an error of the science (or storage) layer, whose message starts with the name
    of the argument at fault, under the name of the option that set it ("slope_deg must be
    ..." as "--slope must be ...", "w1 must be ..." as "--weights: w1 must be ...")."""
    text = str(exc)
    match = re.match(r"^(\w+)", text)
    if match and match.group(1) in option_of:
        name = match.group(1)
        option = option_of[name]
        text = f"{option}: {text}" if name in NAMED_WITH_OPTION else option + text[len(name) :]
    fail(text)


def within(
    option: str, value: float, low: float, high: float, *, low_open: bool = False, note: str = ""
) -> None:
    """Fail unless ``value`` is in [low, high] (in (low, high] with ``low_open``); NaN fails."""
    above = value > low if low_open else value >= low
    if not (above and value <= high):
        fail(f"{option} must be in {'(' if low_open else '['}{low}, {high}], got {value}{note}")


def given(ctx: typer.Context, name: str) -> bool:
    """Whether the parameter ``name`` was typed on the command line rather than defaulted."""
    # By name: Typer ships its own copy of click, whose ParameterSource is not click's.
    source = ctx.get_parameter_source(name)
    return source is not None and source.name == "COMMANDLINE"


KT_LIMITS: tuple[str, ...] = tuple(
    f"[{lo}, {hi}]" for lo, hi in zip(DEFAULT_KT_LOW, DEFAULT_KT_HIGH, strict=True)
)
"""The PI^2 limits of k and of t as text, for help lines."""


def check_kt(k: float, t: float) -> None:
    """--k and --t within the PI^2 limits, as the API keeps them."""
    within("--k", k, DEFAULT_KT_LOW[0], DEFAULT_KT_HIGH[0])
    within("--t", t, DEFAULT_KT_LOW[1], DEFAULT_KT_HIGH[1])


def check_workers(workers: int | None, option: str = "--workers") -> None:
    """--workers: 1 to the cores this process may use; more would only share those cores.
    ``option``: how the value was given (the option, or its environment variable)."""
    if workers is not None:
        from exogait.sessions.runner import default_workers

        within(option, workers, 1, default_workers(), note=" (the cores this process has)")


def parse_weights(text: str | None) -> CostWeights:
    """``--weights w1,w2,w3`` (1/3 each when not given); a ValueError names w1, w2 or w3."""
    return CostWeights() if text is None else CostWeights.parse(text)


def cannot_write(option: str, path: Path, exc: OSError) -> None:
    """Fail with the OSError met writing ``path`` (or its directory: ``exc.filename``)."""
    fail(f"{option}: cannot write {exc.filename or path}: {exc.strerror or exc}")


def check_output(option: str, path: Path) -> None:
    """Fail now, before the work, if the output file ``path`` cannot be written."""
    from exogait.server.outputs import check_file

    try:
        check_file(path)
    except OSError as exc:
        cannot_write(option, path, exc)


def finite_or_none(value: object) -> object:
    """``value`` with every float that is not finite replaced by None, in nested dicts and lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite_or_none(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def json_text(value: object) -> str:
    """Strict JSON for ``--json``: NaN and Infinity are not JSON (json.dumps writes them
    anyway), so a number that is not finite, such as a mean over no stable step, is null."""
    return json.dumps(finite_or_none(value), allow_nan=False)


def version_callback(value: bool) -> None:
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


@app.command()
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


PatientMass = Annotated[
    float,
    typer.Option(
        "--patient-mass", help=f"Patient mass, kg ({MASS_RANGE_KG[0]:g}-{MASS_RANGE_KG[1]:g})."
    ),
]
PatientHeight = Annotated[
    float,
    typer.Option(
        "--patient-height",
        help=f"Patient height, m ({HEIGHT_RANGE_M[0]:.2f}-{HEIGHT_RANGE_M[1]:.2f}).",
    ),
]
Slope = Annotated[float, typer.Option("--slope", help="Uphill slope, degrees (0-20).")]
Weights = Annotated[
    str | None,
    typer.Option(
        "--weights",
        help=f"Cost weights w1,w2,w3 of eq. (7), each 0-{MAX_WEIGHT:g}.",
        show_default="1/3 each",
    ),
]
Workers = Annotated[
    int | None, typer.Option("--workers", help="Worker processes (default: all cores).")
]


@app.command()
def model(
    xml: Annotated[Path, typer.Option("--xml", help="Where to write the MJCF file.")],
    patient_mass: PatientMass = 75.0,
    patient_height: PatientHeight = 1.75,
    slope: Slope = 12.0,
) -> None:
    """Write a patient's HEHA model as MJCF, for MuJoCo's own viewer."""
    from exogait.models.heha import to_xml

    try:
        patient = Patient(mass_kg=patient_mass, height_m=patient_height)
        terrain = Terrain(slope_deg=slope)
    except ValueError as exc:
        fail_on(exc)
    check_output("--xml", xml)
    try:
        with replacing(xml) as f:
            f.write(to_xml(patient, terrain))
    except OSError as exc:
        cannot_write("--xml", xml, exc)
    typer.echo(f"wrote {xml} ({patient_mass:g} kg, {patient_height:g} m, slope {slope:g} deg)")


def print_episode(result: EpisodeResult) -> None:
    """A readable per-step table and the episode summary."""
    spec = result.spec
    typer.echo(
        f"{'step':>4} {'leg':>3} {'stable':>6} {'crutch N':>9} {'%BW':>5} {'Vp deg2':>8} "
        f"{'Zcom m':>7} {'g m':>6} {'h m':>6} {'time s':>6}"
    )
    for st in result.steps:
        typer.echo(
            f"{st.index + 1:>4} {st.swing_side:>3} {'yes' if st.stable else 'NO':>6} "
            f"{st.crutch_load_n:>9.1f} {100 * st.crutch_load_bw:>5.1f} "
            f"{st.pitch_variance_deg2:>8.2f} {st.z_com_m:>7.3f} {st.g_m:>6.3f} {st.h_m:>6.3f} "
            f"{st.duration_s:>6.2f}"
        )
    typer.echo(
        f"stable steps m = {result.m}/{spec.n_steps}   cost R = {result.cost:.4f} "
        f"({spec.cost_form})   trunk advance {result.trunk_advance_m:.2f} m"
    )
    if result.fall:
        typer.echo(f"stopped: {result.fall} at t = {result.fall_time_s:.2f} s")


@app.command()
def episode(
    ctx: typer.Context,
    k: Annotated[
        float, typer.Option("--k", help=f"Gait parameter k of eq. (1), in {KT_LIMITS[0]}.")
    ] = gait.DOCUMENTED_GAIT[0],
    t: Annotated[
        float,
        typer.Option("--t", help=f"Gait parameter t of eq. (1), metres, in {KT_LIMITS[1]}."),
    ] = gait.DOCUMENTED_GAIT[1],
    slope: Slope = 12.0,
    steps: Annotated[
        int, typer.Option("--steps", help=f"Steps N of the episode, 1-{MAX_EPISODE_STEPS}.")
    ] = 6,
    fixed_step: Annotated[
        float | None,
        typer.Option(
            "--fixed-step",
            help=f"Walk the baseline instead: a fixed step length g, metres, up to "
            f"{MAX_FIXED_STEP_M} (takes no --k, --t).",
        ),
    ] = None,
    patient_mass: PatientMass = 75.0,
    patient_height: PatientHeight = 1.75,
    weights: Weights = None,
    paper_cost: Annotated[
        bool, typer.Option("--paper-cost", help="Eq. (7) in raw units instead of normalised.")
    ] = False,
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            help=f"Seed of the crutch-placement jitter (needs --crutch-jitter), 0-{MAX_SEED}.",
        ),
    ] = 0,
    crutch_jitter: Annotated[
        float,
        typer.Option(
            "--crutch-jitter",
            help=f"Pilot's crutch placement jitter, m (SD), up to {MAX_CRUTCH_JITTER_M}.",
        ),
    ] = 0.0,
    runs: Annotated[
        int,
        typer.Option(
            "--runs",
            help=f"Walk the gait this many times, 1-{MAX_RUNS}, with the jitter seeded --seed, "
            "--seed + 1, ... (needs --crutch-jitter): how often it walks all N steps.",
        ),
    ] = 1,
    workers: Workers = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print every metric as JSON.")] = False,
    with_motion: Annotated[
        bool, typer.Option("--with-motion", help="With --json: include the recorded motion.")
    ] = False,
) -> None:
    """Walk one episode by physics; print its metrics and cost.

    Per step and for the episode, with the cost of eq. (7). With --runs, the same gait under
    crutch jitter several times: a line per run and how many walked all N steps. An option
    that would change nothing is an error: --k or --t with --fixed-step, --with-motion without
    --json, --seed without --crutch-jitter, --runs without --crutch-jitter, --workers without
    --runs.
    """
    if fixed_step is not None:
        for option in ("k", "t"):
            if given(ctx, option):
                fail(f"--{option}: a --fixed-step episode has no k or t; give one or the other")
    if with_motion and not as_json:
        fail("--with-motion: the motion is printed only with --json")
    if given(ctx, "seed") and crutch_jitter == 0.0:
        fail("--seed: it seeds the crutch-placement jitter, which is off without --crutch-jitter")
    within("--runs", runs, 1, MAX_RUNS)
    if given(ctx, "runs") and crutch_jitter == 0.0:  # given at all, as --seed (even 1)
        fail("--runs: without --crutch-jitter every run walks the same episode")
    if runs > 1 and with_motion:
        fail("--with-motion: the motion is printed for a single run only, not with --runs")
    if workers is not None and runs == 1:
        fail("--workers: one episode walks on one core; give --runs to walk several")
    check_workers(workers)
    check_kt(k, t)
    within("--steps", steps, 1, MAX_EPISODE_STEPS)
    if fixed_step is not None:
        within("--fixed-step", fixed_step, 0.0, MAX_FIXED_STEP_M, low_open=True)
    within("--crutch-jitter", crutch_jitter, 0.0, MAX_CRUTCH_JITTER_M)
    within("--seed", seed, 0, MAX_SEED)
    from exogait.models.episode import EpisodeSpec, run_episode

    try:
        spec = EpisodeSpec(
            k=k,
            t=t,
            slope_deg=slope,
            n_steps=steps,
            fixed_step_m=fixed_step,
            patient=Patient(mass_kg=patient_mass, height_m=patient_height),
            weights=parse_weights(weights),
            cost_form="paper" if paper_cost else "normalised",
            seed=seed,
            crutch_jitter_m=crutch_jitter,
            record=with_motion,
        )
        check = JitterCheck(spec, runs, crutch_jitter, seed) if runs > 1 else None
    except ValueError as exc:
        fail_on(exc)
    if check is not None:
        walk_runs(check, workers, as_json)
        return
    result = run_episode(spec)
    if as_json:
        out = {**result.metrics(), "stamp": science_stamp()}
        if with_motion and result.motion is not None:
            out["motion"] = {
                "t": result.motion.t.tolist(),
                "qpos": result.motion.qpos.tolist(),
                "phase": result.motion.phase.tolist(),
                "step": result.motion.step.tolist(),
            }
        typer.echo(json_text(out))
    else:
        print_episode(result)


def walk_runs(check: JitterCheck, workers: int | None, as_json: bool) -> None:
    """``exogait episode --runs``: the runs of ``check``, a line each (or JSON), and how many
    walked all N steps."""
    import sys

    from exogait.models.jitter import walk_check
    from exogait.sessions.runner import EpisodePool, default_workers

    spec, runs = check.base, check.runs
    if workers is None:  # no more workers than runs
        workers = min(runs, default_workers())
    with interruptible(lambda: "no result"), EpisodePool(workers) as pool:
        if not as_json and sys.stderr.isatty():
            typer.echo(f"walking {runs} runs on {pool.workers} worker(s)...", err=True)
        outcome = walk_check(check, pool.walk)
    runs_walked = list(zip(check.seeds, outcome.results, strict=True))
    if as_json:
        payload = {
            "runs": [{"seed": seed, **r.metrics()} for seed, r in runs_walked],
            "n_runs": runs,
            "crutch_jitter_m": check.jitter_m,
            "walked_all_steps": outcome.walked_all_steps,
            "stamp": science_stamp(),
        }
        typer.echo(json_text(payload))
        return
    typer.echo(f"{'seed':>10} {'m':>6} {'cost R':>8} {'crutch N':>9} {'advance m':>9}  stopped by")
    for seed, r in runs_walked:
        typer.echo(
            f"{seed:>10} {f'{r.m}/{spec.n_steps}':>6} {r.cost:>8.4f} "
            f"{r.mean_crutch_load_n:>9.1f} {r.trunk_advance_m:>9.2f}  {r.fall or '-'}"
        )
    typer.echo(outcome.summary())


def parse_pair(option: str, text: str) -> tuple[float, float]:
    """Two comma-separated numbers, e.g. ``--sigma 0.25,0.09``."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        fail(f"{option}: expected two numbers like 0.25,0.09, got {text!r}")
    if len(values) != 2:
        fail(f"{option}: expected two numbers like 0.25,0.09, got {text!r}")
    return values  # type: ignore[return-value]


HISTORY_COLUMNS = (
    "update",
    "k",
    "t",
    "cost",
    "stable_steps",
    "crutch_load_n",
    "pitch_variance_deg2",
    "step_length_m",
    "k_next",
    "t_next",
)


def history_rows(learner: Learner) -> list[tuple[object, ...]]:
    """One row per update: the evaluated theta and the paper's Fig. 6 quantities."""
    rows = []
    for u in learner.history:
        ev = u.evaluation
        nxt = u.theta_next or (None, None)
        rows.append(
            (
                u.index,
                *u.theta,
                ev.cost,
                ev.m,
                ev.crutch_load_n,
                ev.pitch_variance_deg2,
                ev.step_length_m,
                *nxt,
            )
        )
    return rows


@app.command()
def learn(
    k0: Annotated[float, typer.Option("--k0", help=f"Starting k, in {KT_LIMITS[0]}.")],
    t0: Annotated[float, typer.Option("--t0", help=f"Starting t, metres, in {KT_LIMITS[1]}.")],
    slope: Slope = 12.0,
    steps: Annotated[
        int, typer.Option("--steps", help=f"Steps N per episode, 1-{MAX_EPISODE_STEPS}.")
    ] = 6,
    rollouts: Annotated[
        int,
        typer.Option(
            "--rollouts", help=f"Rollouts K per update, {ROLLOUTS_RANGE[0]}-{ROLLOUTS_RANGE[1]}."
        ),
    ] = 5,
    updates: Annotated[int, typer.Option("--updates", help=f"Most updates, 1-{MAX_UPDATES}.")] = 20,
    sigma: Annotated[
        str,
        typer.Option(
            "--sigma",
            help=f"Exploration SD for k,t, each 0-{MAX_SIGMA:g}, not both 0 (decays 0.85 per "
            "update once a gait walks a step).",
        ),
    ] = "0.25,0.09",
    lam: Annotated[
        float,
        typer.Option(
            "--lambda", help=f"PI^2 temperature of eq. (10), above 0 and up to {MAX_LAMBDA:g}."
        ),
    ] = 0.1,
    weights: Weights = None,
    patient_mass: PatientMass = 75.0,
    patient_height: PatientHeight = 1.75,
    seed: Annotated[
        int, typer.Option("--seed", help=f"Seed of the PI^2 exploration, 0-{MAX_SEED}.")
    ] = 0,
    workers: Workers = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the full history as JSON.")
    ] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Write the history as CSV.")] = None,
) -> None:
    """Learn [k, t] by PI^2 over episodes (the paper's Table 1).

    Prints the evaluation episode of every update and the result, the best evaluated gait.
    """
    import csv
    import sys

    from exogait.models.learning import LearnSpec
    from exogait.sessions.runner import EpisodePool, LearningJob

    within("--steps", steps, 1, MAX_EPISODE_STEPS)
    within("--rollouts", rollouts, *ROLLOUTS_RANGE)
    within("--updates", updates, 1, MAX_UPDATES)
    sigmas = parse_pair("--sigma", sigma)
    for value in sigmas:
        within("--sigma", value, 0.0, MAX_SIGMA, note=" (each of k and t)")
    within("--lambda", lam, 0.0, MAX_LAMBDA, low_open=True)
    within("--seed", seed, 0, MAX_SEED)
    check_workers(workers)
    try:
        spec = LearnSpec(
            k0=k0,
            t0=t0,
            slope_deg=slope,
            n_steps=steps,
            n_rollouts=rollouts,
            n_updates=updates,
            sigma=sigmas,
            lam=lam,
            weights=parse_weights(weights),
            patient=Patient(mass_kg=patient_mass, height_m=patient_height),
            seed=seed,
        )
        pool = EpisodePool(workers)
    except ValueError as exc:
        fail_on(exc)
    if out is not None:
        check_output("--out", out)
    show_bar = sys.stderr.isatty() and not as_json
    done = [0]  # evaluated updates, for the message of an interrupted job
    with (
        interruptible(
            lambda: (
                f"after {done[0]} evaluated update(s), no result"
                + ("" if out is None else f"; {out} not written")
            )
        ),
        pool,
        typer.progressbar(
            length=updates + 1, label="PI^2 updates", file=sys.stderr, hidden=not show_bar
        ) as bar,
    ):

        def progress(event) -> None:
            done[0] = event.index + 1
            bar.update(1)
            if not show_bar and not as_json:
                typer.echo(
                    f"update {event.index:>2}: k={event.theta[0]:.3f} t={event.theta[1]:.3f}"
                    f" cost={event.cost:.4f} m={event.m}/{event.n_steps}"
                    f" elapsed {event.elapsed_s:.0f} s",
                    err=True,
                )

        learner = LearningJob(spec, pool, on_update=progress).run()
    rows = history_rows(learner)
    # The results go to stdout first: should the CSV fail after all (a disk filled up during
    # the job), the job is not lost with it.
    if as_json:
        payload = {
            "spec": spec.to_dict(),
            "stop_reason": learner.stop_reason,
            "theta": learner.result.theta,
            "result_update": learner.result.index,
            "history": [u.to_dict() for u in learner.history],
            "stamp": science_stamp(),
        }
        typer.echo(json_text(payload))
    else:
        print_history(learner, rows, steps)
    if out is not None:
        try:
            with replacing(out, newline="") as f:
                writer = csv.writer(f)
                writer.writerow(HISTORY_COLUMNS)
                writer.writerows(rows)
        except OSError as exc:
            cannot_write("--out", out, exc)


@contextmanager
def interruptible(said: Callable[[], str]) -> Iterator[None]:
    """Ctrl-C (or SIGTERM) during long work: print ``said()`` (how far it got, what was
    written), then exit 130 as an interrupted command does, rather than end silently."""
    import signal

    def stop(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    except KeyboardInterrupt:
        typer.echo(f"\ninterrupted: {said()}", err=True)
        raise typer.Exit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)


def print_history(learner: Learner, rows: list[tuple[object, ...]], steps: int) -> None:
    """A readable table of a learning job's updates and its result."""
    best = learner.result
    typer.echo(f"{'update':>6} {'k':>7} {'t':>7} {'cost':>8} {'m':>3} {'crutch N':>9} {'g m':>6}")
    for r in rows:
        load = "-" if r[5] is None else f"{r[5]:.1f}"
        g = "-" if r[7] is None else f"{r[7]:.3f}"
        typer.echo(f"{r[0]:>6} {r[1]:>7.3f} {r[2]:>7.3f} {r[3]:>8.4f} {r[4]:>3} {load:>9} {g:>6}")
    typer.echo(
        f"stopped: {learner.stop_reason} after {len(learner.history) - 1} updates; "
        f"learned [k, t] = [{best.theta[0]:.3f}, {best.theta[1]:.3f}] (update {best.index}, "
        f"the best evaluated), m = {best.evaluation.m}/{steps}, cost {best.evaluation.cost:.4f}"
    )


users_app = typer.Typer(
    help="Clinician and admin accounts and their API tokens.", no_args_is_help=True
)
app.add_typer(users_app, name="users")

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
    from exogait.sessions.db import SchemaOutdated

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
    raise AssertionError("unreachable")  # fail() raised


def open_db(db: str | None, upgrade: bool = False):
    """The database, given the schema if it has none, and upgraded to this version's schema
    if ``upgrade`` (else an older schema is an error); ``on_database`` for the errors."""
    from exogait.sessions import open_database

    return on_database(db, lambda: open_database(db, upgrade=upgrade))


USER_OPTION_OF = {"name": "NAME", "role": "--role"}
"""Argument names of ``exogait.sessions.users`` and what the users commands call them."""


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
    return f"{when.astimezone(UTC):%Y-%m-%d %H:%M} UTC"


UserName = Annotated[str, typer.Argument(help="User name.")]


@users_app.command("add")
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


@users_app.command("token")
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


@users_app.command("revoke")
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


@users_app.command("list")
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


db_app = typer.Typer(
    help="The database's schema: its revision, and upgrades.", no_args_is_help=True
)
app.add_typer(db_app, name="db")


@db_app.command("status")
def db_status(db: DbOption = None) -> None:
    """Show the database's schema revision beside this exogait's.

    Exit code 0 when they are the same, 1 when the database needs `exogait db upgrade` (or
    has no schema yet), 3 when its schema is newer than this exogait's (2: an error).
    """
    from sqlalchemy.engine import make_url

    from exogait.sessions import resolve_url
    from exogait.sessions.db import HEAD_REVISION, REVISIONS, schema_revision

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


@db_app.command("upgrade")
def db_upgrade(db: DbOption = None) -> None:
    """Upgrade the database's schema to this exogait's (no server runs).

    Back the database up first. Refused while a server serves the database (stop it first).
    `exogait serve` upgrades at start too; the other commands refuse an older schema.
    """
    from exogait.sessions.db import HEAD_REVISION, schema_revision
    from exogait.sessions.lease import ServerLease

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


@app.command()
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
    import errno
    import socket

    from sqlalchemy.engine import make_url

    from exogait.server import serve as serving
    from exogait.server.app import create_app
    from exogait.sessions import users as user_store
    from exogait.sessions.db import HEAD_REVISION, schema_revision
    from exogait.sessions.lease import ServerLease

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
    if live_port is not None:
        if no_live:
            fail("--live-port: there is no live view with --no-live; give one or the other")
        if not 0 <= live_port < 65536:
            fail(f"--live-port must be in 0-65535, got {live_port}")
        if live_port == port:
            fail(f"--live-port: {live_port} is --port already; the live view needs its own")
    # Whatever can fail does so before the database is touched (a taken port), or before any
    # job is (another server on this database), with its reason.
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
            for sock in sockets:
                sock.close()
            fail(f"--live-port: cannot listen on 127.0.0.1:{live_port}: {exc.strerror}")
    lease = on_database(db, lambda: ServerLease(db))
    try:
        before = on_database(db, lambda: schema_revision(db))
        database = open_db(db, upgrade=not no_upgrade)  # the lease held: no other server uses it
        no_users = on_database(db, lambda: not user_store.list_users(database))
    except BaseException:  # (fail() raises): a database that cannot be opened keeps no lock
        lease.release()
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


@app.command()
def reproduce(
    out: Annotated[
        Path, typer.Option("--out", help="Directory for report.md, the CSVs and the PNGs.")
    ] = Path("reproduction"),
    quick: Annotated[
        bool, typer.Option("--quick", help="Every table, smaller: under a minute.")
    ] = False,
    workers: Workers = None,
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


@bench_app.command("episode")
def bench_episode(
    slope: Slope = 12.0,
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


@bench_app.command("learn")
def bench_learn(
    workers: Workers = None,
    k0: Annotated[float, typer.Option("--k0", help=f"Starting k, in {KT_LIMITS[0]}.")] = 2.0,
    t0: Annotated[
        float, typer.Option("--t0", help=f"Starting t, metres, in {KT_LIMITS[1]}.")
    ] = 0.1,
) -> None:
    """Wall time and parallel efficiency of the paper's learning job.

    20 updates x (5 + 1) episodes of N = 6 steps.
    """
    from exogait.models.learning import LearnSpec
    from exogait.server.bench.learning import bench_learn as run_bench
    from exogait.sessions.runner import default_workers

    check_workers(workers)
    n = default_workers() if workers is None else workers
    try:
        spec = LearnSpec(k0=k0, t0=t0)
    except ValueError as exc:
        fail_on(exc)
    for line in run_bench(spec, n):
        typer.echo(line)


@bench_app.command("web")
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


@bench_app.command("api")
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
