"""``exogait certify``: how often a gait walks all N steps in perturbed episodes
(``models/certification.py``), with a Wilson 95 % interval."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

from exogait.models import gait
from exogait.models.certification import (
    BATCH_PER_WORKER,
    CERTIFICATION_STEPS,
    DEFAULT_RUNS,
    MAX_RUNS,
)
from exogait.models.limits import MAX_EPISODE_STEPS, MAX_SEED
from exogait.models.patient import DEFAULT_DEVICE, Patient
from exogait.models.perturbation import DEFAULT_FRICTION_RANGE, Perturbation
from exogait.server.cli.common import (
    OPTION_OF_PERTURBED,
    CrutchSdOption,
    FrictionMaxOption,
    FrictionMinOption,
    HipTorqueOption,
    KneeTorqueOption,
    KOption,
    MassErrorOption,
    PatientHeightOption,
    PatientMassOption,
    SlopeErrorOption,
    SlopeOption,
    TOption,
    WorkersOption,
    check_friction,
    check_kt,
    check_slope,
    check_workers,
    device_limits,
    fail_on,
    interruptible,
    json_text,
    within,
)
from exogait.sessions.stamp import science_stamp

if TYPE_CHECKING:  # the simulation (MuJoCo) is imported by the commands that run it
    from exogait.models.certification import CertificationCheck

DEFAULT = Perturbation()


def certify(
    slope: SlopeOption,
    k: KOption = gait.DOCUMENTED_GAIT[0],
    t: TOption = gait.DOCUMENTED_GAIT[1],
    steps: Annotated[
        int, typer.Option("--steps", help=f"Steps N of each episode, 1-{MAX_EPISODE_STEPS}.")
    ] = CERTIFICATION_STEPS,
    runs: Annotated[
        int, typer.Option("--runs", help=f"Perturbed episodes to walk, 1-{MAX_RUNS}.")
    ] = DEFAULT_RUNS,
    seed: Annotated[
        int,
        typer.Option("--seed", help=f"Seed of the first run (run i: seed + i), 0-{MAX_SEED}."),
    ] = 0,
    patient_mass: PatientMassOption = 75.0,
    patient_height: PatientHeightOption = 1.75,
    hip_torque: HipTorqueOption = DEFAULT_DEVICE.hip_torque_nm,
    knee_torque: KneeTorqueOption = DEFAULT_DEVICE.knee_torque_nm,
    crutch_sd: CrutchSdOption = DEFAULT.crutch_sd_m,
    slope_error: SlopeErrorOption = DEFAULT.slope_error_deg,
    friction_min: FrictionMinOption = DEFAULT_FRICTION_RANGE[0],
    friction_max: FrictionMaxOption = DEFAULT_FRICTION_RANGE[1],
    mass_error: MassErrorOption = DEFAULT.mass_error,
    workers: WorkersOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the certification as JSON.")] = (
        False
    ),
) -> None:
    """Certify a gait: how often it walks in perturbed episodes.

    Walks it in --runs perturbed episodes of --steps steps (crutch placement, slope, friction
    and patient mass drawn per run) and counts the runs that walk all of them, with a Wilson
    95 % interval.

    The defaults are issue 24's: the documented gait, 100 runs of 10 steps, crutch placement
    1 cm SD, slope error +-2 degrees, friction 0.7-0.9, mass +-10 %.
    """
    check_kt(k, t)
    within("--steps", steps, 1, MAX_EPISODE_STEPS)
    within("--runs", runs, 1, MAX_RUNS)
    within("--seed", seed, 0, MAX_SEED)
    check_friction(friction_min, friction_max)
    check_workers(workers)
    from exogait.sessions.requests import (
        CertificationParams,
        PerturbationParams,
        certification_check,
    )

    try:
        # The science's checks first, in its words (named by their options): the request
        # model's errors are worded for the API.
        patient = Patient(mass_kg=patient_mass, height_m=patient_height)
        check_slope(slope)
        limits = device_limits(hip_torque, knee_torque)
        asked = Perturbation(crutch_sd, slope_error, (friction_min, friction_max), mass_error)
        params = CertificationParams(
            k=k,
            t=t,
            slope_deg=slope,
            n_steps=steps,
            runs=runs,
            seed=seed,
            perturbation=PerturbationParams(**asked.as_dict()),
            **limits,
        )
        check = certification_check(params, patient)
    except ValueError as exc:
        fail_on(exc, OPTION_OF_PERTURBED)
    walk_certification(check, workers, as_json)


def walk_certification(check: CertificationCheck, workers: int | None, as_json: bool) -> None:
    """Walk ``check`` on a pool of its own, a progress bar at a terminal (else a line per batch
    on stderr, unless ``as_json``), and print the certification."""
    import sys
    import time

    from exogait.models.certification import certify
    from exogait.sessions.runner import EpisodePool, default_workers

    if workers is None:  # no more workers than runs
        workers = min(check.runs, default_workers())
    show_bar = sys.stderr.isatty() and not as_json
    done = [0]
    started = time.perf_counter()
    with (
        interruptible(lambda: f"after {done[0]} of {check.runs} runs, no certification"),
        EpisodePool(workers) as pool,
        typer.progressbar(
            length=check.runs, label="perturbed runs", file=sys.stderr, hidden=not show_bar
        ) as bar,
    ):

        def progress(walked: int, runs: int) -> None:
            bar.update(walked - done[0])
            done[0] = walked
            if not show_bar and not as_json:
                typer.echo(f"walked {walked} of {runs} runs", err=True)

        certification = certify(
            check, pool.walk, batch=BATCH_PER_WORKER * pool.workers, progress=progress
        )
    elapsed = time.perf_counter() - started
    if as_json:
        typer.echo(json_text({**certification.as_dict(), "stamp": science_stamp()}))
        return
    base = check.base
    typer.echo(
        f"[k, t] = [{base.k:g}, {base.t:g}] on {base.slope_deg:g} deg, "
        f"{base.patient.mass_kg:g} kg / {base.patient.height_m:g} m: {certification.summary()}"
    )
    typer.echo(
        f"perturbed by {check.perturbation.describe()}; seeds {check.seeds[0]}-"
        f"{check.seeds[-1]}; {elapsed:.0f} s on {pool.workers} worker(s)"
    )
