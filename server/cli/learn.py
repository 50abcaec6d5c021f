"""``exogait learn``: learn [k, t] by PI^2 over episodes, the paper's Table 1, with its
history as a table, as JSON or as a CSV."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from exogait.models.certification import MAX_RUNS
from exogait.models.cost import DEFAULT_COST_FORM, check_cost_form
from exogait.models.limits import (
    CERTIFY_RUNS,
    MAX_EPISODE_STEPS,
    MAX_LAMBDA,
    MAX_ROBUST_RUNS,
    MAX_SEED,
    MAX_SIGMA,
    MAX_UPDATES,
    ROBUST_RUNS,
    ROLLOUTS_RANGE,
)
from exogait.models.patient import DEFAULT_DEVICE, Patient
from exogait.models.perturbation import DEFAULT_FRICTION_RANGE, Perturbation
from exogait.models.pi2 import DEFAULT_KT_HIGH, DEFAULT_KT_LOW
from exogait.server.cli.common import (
    KT_LIMITS,
    OPTION_OF_PERTURBED,
    CostOption,
    CrutchSdOption,
    FrictionMaxOption,
    FrictionMinOption,
    HipTorqueOption,
    KneeTorqueOption,
    MassErrorOption,
    PatientHeightOption,
    PatientMassOption,
    SlopeErrorOption,
    SlopeOption,
    WeightsOption,
    WorkersOption,
    cannot_write,
    check_friction,
    check_output,
    check_slope,
    check_workers,
    device_limits,
    fail,
    fail_on,
    given,
    interruptible,
    json_text,
    request_weights,
    within,
)
from exogait.server.outputs import replacing
from exogait.sessions.stamp import science_stamp

if TYPE_CHECKING:  # the simulation (MuJoCo) is imported by the commands that run it
    from exogait.models.learning import Learner, LearnSpec
    from exogait.sessions.runner import EpisodePool, UpdateEvent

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
"""The columns of ``--out``: a row per update."""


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


def check_start(k0: float, t0: float, sigma: tuple[float, float]) -> None:
    """--k0, --t0 and --sigma as the science's learning job checks them, in its words and
    its order: finite starts, some exploration, starts within the PI^2 limits. (Each --sigma
    value is within its range already.)"""
    for option, value in (("--k0", k0), ("--t0", t0)):
        if not math.isfinite(value):
            fail(f"{option} must be finite, got {value}")
    if max(sigma) == 0.0:  # PI^2 would try theta alone, update after update
        fail(f"--sigma must not be all zero (no exploration), got {sigma}")
    for option, value, low, high in (
        ("--k0", k0, DEFAULT_KT_LOW[0], DEFAULT_KT_HIGH[0]),
        ("--t0", t0, DEFAULT_KT_LOW[1], DEFAULT_KT_HIGH[1]),
    ):
        if not low <= value <= high:
            fail(f"{option} must be within the bounds [{low}, {high}], got {value}")


DEFAULT = Perturbation()


def learn(
    ctx: typer.Context,
    k0: Annotated[float, typer.Option("--k0", help=f"Starting k, in {KT_LIMITS[0]}.")],
    t0: Annotated[float, typer.Option("--t0", help=f"Starting t, metres, in {KT_LIMITS[1]}.")],
    slope: SlopeOption = 12.0,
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
    weights: WeightsOption = None,
    cost: CostOption = DEFAULT_COST_FORM,
    patient_mass: PatientMassOption = 75.0,
    patient_height: PatientHeightOption = 1.75,
    hip_torque: HipTorqueOption = DEFAULT_DEVICE.hip_torque_nm,
    knee_torque: KneeTorqueOption = DEFAULT_DEVICE.knee_torque_nm,
    seed: Annotated[
        int, typer.Option("--seed", help=f"Seed of the PI^2 exploration, 0-{MAX_SEED}.")
    ] = 0,
    robust_runs: Annotated[
        int,
        typer.Option(
            "--robust-runs",
            help=f"Perturbed episodes that rate each candidate gait, 1-{MAX_ROBUST_RUNS} (the "
            "same worlds for every candidate of an update); 1: one noise-free episode, as the "
            "paper rates them.",
        ),
    ] = ROBUST_RUNS,
    risk: Annotated[
        str,
        typer.Option(
            "--risk", help="How the runs rate a candidate: mean, or cvar (the worst fifth's mean)."
        ),
    ] = "mean",
    certify_runs: Annotated[
        int,
        typer.Option(
            "--certify-runs",
            help=f"Perturbed 10-step episodes that certify the result, 0-{MAX_RUNS} (95 % must "
            "walk all 10: else the next best candidate is certified); 0: no certification.",
        ),
    ] = CERTIFY_RUNS,
    crutch_sd: CrutchSdOption = DEFAULT.crutch_sd_m,
    slope_error: SlopeErrorOption = DEFAULT.slope_error_deg,
    friction_min: FrictionMinOption = DEFAULT_FRICTION_RANGE[0],
    friction_max: FrictionMaxOption = DEFAULT_FRICTION_RANGE[1],
    mass_error: MassErrorOption = DEFAULT.mass_error,
    workers: WorkersOption = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the full history as JSON.")
    ] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Write the history as CSV.")] = None,
) -> None:
    """Learn [k, t] by PI^2 over episodes (the paper's Table 1).

    Each candidate gait is rated by --robust-runs perturbed episodes (the perturbation
    options); the result, the best evaluated gait, is certified by --certify-runs perturbed
    10-step episodes, the next best in turn until one passes. Prints the evaluation of every
    update, the result and its certification. A perturbation option with --robust-runs 1 and
    --certify-runs 0 (no perturbed episode) is an error.
    """
    from exogait.models.learning import LearnSpec
    from exogait.sessions.requests import LearnParams, PerturbationParams, learn_spec
    from exogait.sessions.runner import EpisodePool

    within("--steps", steps, 1, MAX_EPISODE_STEPS)
    within("--rollouts", rollouts, *ROLLOUTS_RANGE)
    within("--updates", updates, 1, MAX_UPDATES)
    sigmas = parse_pair("--sigma", sigma)
    for value in sigmas:
        within("--sigma", value, 0.0, MAX_SIGMA, note=" (each of k and t)")
    within("--lambda", lam, 0.0, MAX_LAMBDA, low_open=True)
    within("--seed", seed, 0, MAX_SEED)
    within("--robust-runs", robust_runs, 1, MAX_ROBUST_RUNS)
    within("--certify-runs", certify_runs, 0, MAX_RUNS)
    check_friction(friction_min, friction_max)
    perturbing = ("crutch_sd", "slope_error", "friction_min", "friction_max", "mass_error")
    if robust_runs == 1 and certify_runs == 0:
        for name in perturbing:
            if given(ctx, name):
                fail(f"--{name.replace('_', '-')}: with --robust-runs 1 and --certify-runs 0 "
                     "the job walks no perturbed episode")  # fmt: skip
    check_workers(workers)
    try:
        # What the request model bounds and the checks above do not, checked first in the
        # science's words and order (the weights, the patient, the start and --sigma, the
        # slope): the model's errors are worded for the API.
        check_cost_form(cost)
        weight_params = request_weights(weights, cost)
        patient = Patient(mass_kg=patient_mass, height_m=patient_height)
        check_start(k0, t0, sigmas)
        check_slope(slope)
        asked = Perturbation(crutch_sd, slope_error, (friction_min, friction_max), mass_error)
        # the robust settings as the science checks them (the job's worlds drawable)
        LearnSpec(k0=k0, t0=t0, slope_deg=slope, patient=patient, risk=risk,  # type: ignore
                  robust_runs=robust_runs, certify_runs=certify_runs,
                  perturbation=asked)  # fmt: skip
        limits = device_limits(hip_torque, knee_torque)
        params = LearnParams(
            k0=k0,
            t0=t0,
            slope_deg=slope,
            n_steps=steps,
            n_rollouts=rollouts,
            n_updates=updates,
            sigma=list(sigmas),
            lam=lam,
            weights=weight_params,
            cost_form=cost,
            seed=seed,
            robust_runs=robust_runs,
            risk=risk,
            certify_runs=certify_runs,
            # (given only where some episode is perturbed: else the request refuses it)
            **(
                {"perturbation": PerturbationParams(**asked.as_dict())}
                if robust_runs > 1 or certify_runs > 0
                else {}
            ),  # fmt: skip
            **limits,
        )
        spec = learn_spec(params, patient)
        pool = EpisodePool(workers)
    except ValueError as exc:
        fail_on(exc, OPTION_OF_PERTURBED)
    if out is not None:
        check_output("--out", out)
    learner = run_job(spec, pool, updates, as_json, out)
    rows = history_rows(learner)
    # The results go to stdout first: should the CSV fail after all (a disk filled up during
    # the job), the job is not lost with it.
    if as_json:
        payload = {
            "spec": spec.to_dict(),
            "stop_reason": learner.stop_reason,
            "theta": learner.result.theta,
            "result_update": learner.result.index,
            "certification": learner.result_certification,
            "certifications": learner.certifications,
            "history": [u.to_dict() for u in learner.history],
            "stamp": science_stamp(),
        }
        typer.echo(json_text(payload))
    else:
        print_history(learner, rows, steps)
    if out is not None:
        write_history(out, rows)


def run_job(
    spec: LearnSpec, pool: EpisodePool, updates: int, as_json: bool, out: Path | None
) -> Learner:
    """The learning job on ``pool``, with a progress bar at a terminal (else a line per
    update on stderr, unless ``as_json``); Ctrl-C says how far it got and that ``out`` was
    not written."""
    import sys

    from exogait.sessions.runner import LearningJob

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

        def progress(event: UpdateEvent) -> None:
            done[0] = event.index + 1
            bar.update(1)
            if not show_bar and not as_json:
                typer.echo(
                    f"update {event.index:>2}: k={event.theta[0]:.3f} t={event.theta[1]:.3f}"
                    f" cost={event.cost:.4f} m={event.m}/{event.n_steps}"
                    f" elapsed {event.elapsed_s:.0f} s",
                    err=True,
                )

        return LearningJob(spec, pool, on_update=progress).run()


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
    for c in learner.certifications:
        low, high = c["interval"]
        typer.echo(
            f"certified update {c['update']} [{c['k']:.3f}, {c['t']:.3f}]: {c['walked']} of "
            f"{c['runs']} walked 10 of 10 (95 % interval {100 * low:.1f}-{100 * high:.1f} %): "
            f"{'passed' if c['passed'] else 'failed'}"
        )
    if learner.spec.certify_runs and not any(c["passed"] for c in learner.certifications):
        typer.echo("no candidate passed the certification: the result is not certified")


def write_history(out: Path, rows: list[tuple[object, ...]]) -> None:
    """``--out``: the history as CSV, replacing the file whole (or leaving it as it was)."""
    import csv

    try:
        with replacing(out, newline="") as f:
            writer = csv.writer(f)
            writer.writerow(HISTORY_COLUMNS)
            writer.writerows(rows)
    except OSError as exc:
        cannot_write("--out", out, exc)
