"""``exogait episode``: walk one episode by physics, or the same gait under crutch jitter
several times (``--runs``: how often it walks all N steps)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated

import typer

from exogait.models import gait
from exogait.models.certification import MAX_RUNS, CertificationCheck
from exogait.models.cost import DEFAULT_COST_FORM, check_cost_form
from exogait.models.limits import (
    MAX_CRUTCH_JITTER_M,
    MAX_EPISODE_STEPS,
    MAX_FIXED_STEP_M,
    MAX_SEED,
)
from exogait.models.patient import DEFAULT_DEVICE, Patient
from exogait.models.perturbation import Perturbation
from exogait.server.cli.common import (
    CostOption,
    HipTorqueOption,
    KneeTorqueOption,
    KOption,
    PatientHeightOption,
    PatientMassOption,
    SlopeOption,
    TOption,
    WeightsOption,
    WorkersOption,
    check_kt,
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
from exogait.sessions.stamp import science_stamp

if TYPE_CHECKING:  # the simulation (MuJoCo) is imported by the commands that run it
    from exogait.models.episode import EpisodeResult


def episode(
    ctx: typer.Context,
    k: KOption = gait.DOCUMENTED_GAIT[0],
    t: TOption = gait.DOCUMENTED_GAIT[1],
    slope: SlopeOption = 12.0,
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
    patient_mass: PatientMassOption = 75.0,
    patient_height: PatientHeightOption = 1.75,
    hip_torque: HipTorqueOption = DEFAULT_DEVICE.hip_torque_nm,
    knee_torque: KneeTorqueOption = DEFAULT_DEVICE.knee_torque_nm,
    weights: WeightsOption = None,
    cost: CostOption = DEFAULT_COST_FORM,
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
    workers: WorkersOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print every metric as JSON.")] = False,
    with_motion: Annotated[
        bool, typer.Option("--with-motion", help="With --json: include the recorded motion.")
    ] = False,
) -> None:
    """Walk one episode by physics; print its metrics and cost.

    Per step and for the episode, with its cost (per metre walked, or eq. (7) by --cost).
    With --runs, the same gait under crutch jitter several times: a line per run and how
    many walked all N steps. An option that would change nothing is an error: --k or --t
    with --fixed-step, --with-motion without --json, --seed without --crutch-jitter, --runs
    without --crutch-jitter, --workers without --runs.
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
    from exogait.models.episode import run_episode
    from exogait.sessions.requests import EpisodeParams, episode_spec

    try:
        # What the request model bounds and the checks above do not, checked first in the
        # science's words and order (the patient, the weights, the slope): the model's errors
        # are worded for the API. (Its bound on --steps, MAX_VIEWED_STEPS, is the live view's;
        # the CLI's, above, is the API's lower one.)
        patient = Patient(mass_kg=patient_mass, height_m=patient_height)
        check_cost_form(cost)
        weight_params = request_weights(weights, cost)
        check_slope(slope)
        limits = device_limits(hip_torque, knee_torque)
        params = EpisodeParams(
            k=k,
            t=t,
            slope_deg=slope,
            n_steps=steps,
            fixed_step_m=fixed_step,
            weights=weight_params,
            cost_form=cost,
            **limits,
        )
        spec = episode_spec(
            params, patient, seed=seed, crutch_jitter_m=crutch_jitter, record=with_motion
        )
        check = None
        if runs > 1:
            check = CertificationCheck(spec, runs, Perturbation.crutch_only(crutch_jitter), seed)
    except ValueError as exc:
        fail_on(exc)
    if check is not None:
        walk_jittered(check, workers, as_json)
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


def _per_metre(x: float) -> str:
    return f"{x:.3f}" if math.isfinite(x) else "-"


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
    e = result.effort
    impulse = result.crutch_impulse_bw_s_per_m  # NaN when the trunk did not advance
    typer.echo(
        f"speed {result.speed_m_s:.3f} m/s   peak torque hip {e.peak_torque_nm['hip']:.0f} / "
        f"knee {e.peak_torque_nm['knee']:.0f} N m (RMS {e.rms_torque_nm['hip']:.0f} / "
        f"{e.rms_torque_nm['knee']:.0f})   crutch impulse "
        f"{f'{impulse:.2f} BW s/m' if math.isfinite(impulse) else '- (no advance)'}   "
        f"peak arm push {result.peak_arm_push_bw:.2f} x patient weight   joint work "
        f"{e.positive_work_j:.0f} J ({_per_metre(result.positive_work_bw_per_m)} per metre and BW)"
    )
    if result.fall:
        typer.echo(f"stopped: {result.fall} at t = {result.fall_time_s:.2f} s")


def walk_jittered(check: CertificationCheck, workers: int | None, as_json: bool) -> None:
    """``exogait episode --runs``: the runs of ``check`` (crutch jitter only), a line each (or
    JSON), and how many walked all N steps."""
    import sys

    from exogait.models.certification import walk_runs
    from exogait.sessions.runner import EpisodePool, default_workers

    spec, runs = check.base, check.runs
    if workers is None:  # no more workers than runs
        workers = min(runs, default_workers())
    with interruptible(lambda: "no result"), EpisodePool(workers) as pool:
        if not as_json and sys.stderr.isatty():
            typer.echo(f"walking {runs} runs on {pool.workers} worker(s)...", err=True)
        outcome = walk_runs(check, pool.walk)
    runs_walked = list(zip(check.seeds, outcome.results, strict=True))
    if as_json:
        payload = {
            "runs": [{"seed": seed, **r.metrics()} for seed, r in runs_walked],
            "n_runs": runs,
            "crutch_jitter_m": check.perturbation.crutch_sd_m,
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
