"""What every command shares: one-line errors under the option's name, range checks, the
options that several commands take, strict JSON output, and Ctrl-C during long work.

Commands print a one-line error naming the option and exit with code 2 on bad input; they never
show a traceback.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NoReturn, TypeVar

import typer

from exogait.models import gait
from exogait.models.cost import DEFAULT_COST_FORM, CostWeights, default_weights
from exogait.models.limits import MAX_CRUTCH_JITTER_M, MAX_SLOPE_ERROR_DEG, MAX_WEIGHT
from exogait.models.patient import (
    FRICTION_RANGE,
    HEIGHT_RANGE_M,
    MASS_RANGE_KG,
    TORQUE_LIMIT_RANGE_NM,
    Exoskeleton,
)
from exogait.models.perturbation import MAX_MASS_ERROR
from exogait.models.pi2 import DEFAULT_KT_HIGH, DEFAULT_KT_LOW

if TYPE_CHECKING:  # pydantic and the simulation (MuJoCo) load with the commands that run
    from exogait.sessions.requests import Weights

T = TypeVar("T")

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
    "w4": "--weights",
    "weights": "--weights",
    "cost_form": "--cost",
    "hip_torque_nm": "--hip-torque",
    "knee_torque_nm": "--knee-torque",
}

NAMED_WITH_OPTION = frozenset({"w1", "w2", "w3", "w4"})
"""Arguments named beside their option in an error, which sets more than one of them."""


def fail(message: str) -> NoReturn:
    """Print a one-line error and exit with the usage-error code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def fail_on(exc: Exception, option_of: dict[str, str] = OPTION_OF) -> NoReturn:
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


def parse_weights(text: str | None, form: str = DEFAULT_COST_FORM) -> CostWeights:
    """``--weights w1,w2,w3,w4`` (three for eq. (7)) for the cost ``form``, its default when
    not given; a ValueError names w1, w2, w3, w4 or weights."""
    if text is None:
        return default_weights(form)
    weights = CostWeights.parse(text)
    if form == "per_metre" and len(text.split(",")) == 3:
        raise ValueError(
            "weights: the per-metre cost takes four weights w1,w2,w3,w4 (w4, joint work: 0 "
            "leaves it out)"
        )
    return weights.check_form(form)


def request_weights(text: str | None, form: str = DEFAULT_COST_FORM) -> Weights | None:
    """``--weights`` as the request's weights of ``exogait.sessions.requests`` (None: the
    form's default). Parsed and checked by the science first, whose errors name the weight
    (the model's would name a field of a JSON body), so that the model never refuses them."""
    from exogait.sessions.requests import Weights

    if text is None:
        return None
    w = parse_weights(text, form)
    w4 = w.w4 if form == "per_metre" else None
    return Weights(w1=w.w1, w2=w.w2, w3=w.w3, w4=w4)


def check_slope(slope_deg: float) -> None:
    """--slope as a gait is planned for it (a ValueError names ``slope_deg``, for
    ``fail_on``): checked before a request model, whose error would be worded for the API."""
    gait.check_slope(slope_deg)


def cannot_write(option: str, path: Path, exc: OSError) -> NoReturn:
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


# The options several commands take, with one help text each.
PatientMassOption = Annotated[
    float,
    typer.Option(
        "--patient-mass", help=f"Patient mass, kg ({MASS_RANGE_KG[0]:g}-{MASS_RANGE_KG[1]:g})."
    ),
]
PatientHeightOption = Annotated[
    float,
    typer.Option(
        "--patient-height",
        help=f"Patient height, m ({HEIGHT_RANGE_M[0]:.2f}-{HEIGHT_RANGE_M[1]:.2f}).",
    ),
]
SlopeOption = Annotated[float, typer.Option("--slope", help="Uphill slope, degrees (0-20).")]
KOption = Annotated[
    float, typer.Option("--k", help=f"Gait parameter k of eq. (1), in {KT_LIMITS[0]}.")
]
TOption = Annotated[
    float, typer.Option("--t", help=f"Gait parameter t of eq. (1), metres, in {KT_LIMITS[1]}.")
]
_TORQUES = f"{TORQUE_LIMIT_RANGE_NM[0]:g}-{TORQUE_LIMIT_RANGE_NM[1]:g}"
HipTorqueOption = Annotated[
    float,
    typer.Option("--hip-torque", help=f"The device's hip motor peak torque, N m ({_TORQUES})."),
]
KneeTorqueOption = Annotated[
    float,
    typer.Option("--knee-torque", help=f"The device's knee motor peak torque, N m ({_TORQUES})."),
]


def device_limits(hip_torque: float, knee_torque: float) -> dict[str, float]:
    """--hip-torque and --knee-torque as the device takes them (a ValueError names the field,
    for ``fail_on``), as request fields."""
    device = Exoskeleton(hip_torque_nm=hip_torque, knee_torque_nm=knee_torque)
    return {"hip_torque_nm": device.hip_torque_nm, "knee_torque_nm": device.knee_torque_nm}


WeightsOption = Annotated[
    str | None,
    typer.Option(
        "--weights",
        help=f"Cost weights w1,w2,w3,w4 (falls, crutches, trunk pitch variance, joint work), "
        f"each 0-{MAX_WEIGHT:g}; three, w1,w2,w3, for eq. (7) (--cost normalised or paper).",
        show_default="1/4 each per metre, 1/3 each (w4 = 0) for eq. (7)",
    ),
]
CostOption = Annotated[
    str,
    typer.Option(
        "--cost",
        help="The cost: per_metre (falls, crutch impulse, trunk pitch variance and joint "
        "work per metre walked), or eq. (7): normalised, paper (raw units).",
    ),
]
CrutchSdOption = Annotated[
    float,
    typer.Option("--crutch-sd", help=f"SD of the crutch placement, m, 0-{MAX_CRUTCH_JITTER_M}."),
]
SlopeErrorOption = Annotated[
    float,
    typer.Option(
        "--slope-error",
        help=f"The true slope is --slope plus a uniform error within +- this, degrees, "
        f"0-{MAX_SLOPE_ERROR_DEG:g}.",
    ),
]
FrictionMinOption = Annotated[
    float,
    typer.Option(
        "--friction-min",
        help=f"Lowest friction coefficient (uniform up to --friction-max), "
        f"{FRICTION_RANGE[0]:g}-{FRICTION_RANGE[1]:g}.",
    ),
]
FrictionMaxOption = Annotated[
    float, typer.Option("--friction-max", help="Highest friction coefficient.")
]
MassErrorOption = Annotated[
    float,
    typer.Option(
        "--mass-error",
        help=f"The patient's mass times a uniform factor within 1 +- this, "
        f"0 to below {MAX_MASS_ERROR:g}.",
    ),
]
OPTION_OF_PERTURBED = {
    **OPTION_OF,
    "crutch_sd_m": "--crutch-sd",
    "slope_error_deg": "--slope-error",
    "friction_range": "--friction-min/--friction-max",
    "mass_error": "--mass-error",
    "perturbation": "the perturbation (--crutch-sd, --slope-error, --friction-min/-max, "
    "--mass-error)",
    "robust_runs": "--robust-runs",
    "risk": "--risk",
    "certify_runs": "--certify-runs",
}
"""The options of a perturbation (``certify``, ``learn``), for the science's errors
(``fail_on``)."""


def check_friction(friction_min: float, friction_max: float) -> None:
    """--friction-min and --friction-max within the friction the terrain takes."""
    within("--friction-min", friction_min, *FRICTION_RANGE)
    within("--friction-max", friction_max, *FRICTION_RANGE)


WorkersOption = Annotated[
    int | None, typer.Option("--workers", help="Worker processes (default: all cores).")
]
