"""One path from a request to a spec: what a clinician asks to walk or to learn, in pydantic.

The REST API's bodies (``server.api.schemas``) extend these models; the CLI and the live view fill
them from their options and controls. Each turns into the science's spec through one function
here: ``episode_spec`` (an ``EpisodeSpec``), ``learn_spec`` (a ``LearnSpec``),
``certification_check`` (a ``CertificationCheck``), ``cost_weights`` (the cost's
``CostWeights``). Bounds follow the science layer: slopes 0-20 degrees, [k, t]
within the clinician limits of ``pi2.py``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from exogait.models.certification import (
    CERTIFICATION_STEPS,
    DEFAULT_RUNS,
    MAX_RUNS,
    CertificationCheck,
)
from exogait.models.cost import DEFAULT_COST_FORM, CostForm, CostWeights, default_weights
from exogait.models.episode import EpisodeSpec
from exogait.models.gait import DOCUMENTED_GAIT, MAX_SLOPE_DEG
from exogait.models.learning import LearnSpec
from exogait.models.learning_records import Risk
from exogait.models.limits import (
    CERTIFY_RUNS,
    MAX_CRUTCH_JITTER_M,
    MAX_EPISODE_STEPS,
    MAX_FIXED_STEP_M,
    MAX_LAMBDA,
    MAX_ROBUST_RUNS,
    MAX_SEED,
    MAX_SIGMA,
    MAX_SLOPE_ERROR_DEG,
    MAX_UPDATES,
    MAX_VIEWED_STEPS,
    MAX_WEIGHT,
    ROBUST_RUNS,
    ROLLOUTS_RANGE,
)
from exogait.models.patient import (
    DEFAULT_DEVICE,
    FRICTION_RANGE,
    TORQUE_LIMIT_RANGE_NM,
    Exoskeleton,
    Patient,
)
from exogait.models.perturbation import DEFAULT_FRICTION_RANGE, MAX_MASS_ERROR, Perturbation
from exogait.models.pi2 import DEFAULT_KT_HIGH, DEFAULT_KT_LOW


class Strict(BaseModel):
    # strict: a JSON number is not a string and a boolean is not a count ("n_steps": true
    # would otherwise walk 1 step); JSON integers are still accepted where a float is asked.
    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, str_strip_whitespace=True, strict=True
    )


K = Annotated[float, Field(ge=DEFAULT_KT_LOW[0], le=DEFAULT_KT_HIGH[0], description="k of eq. (1)")]
T = Annotated[
    float, Field(ge=DEFAULT_KT_LOW[1], le=DEFAULT_KT_HIGH[1], description="t of eq. (1), m")
]
Slope = Annotated[float, Field(ge=0.0, le=MAX_SLOPE_DEG, description="uphill slope, degrees")]
FixedStep = Annotated[float, Field(gt=0.0, le=MAX_FIXED_STEP_M)]
Weight = Annotated[float, Field(ge=0.0, le=MAX_WEIGHT)]
HipTorque = Annotated[
    float,
    Field(ge=TORQUE_LIMIT_RANGE_NM[0], le=TORQUE_LIMIT_RANGE_NM[1],
          description="the device's hip motor peak torque, N m"),
]  # fmt: skip
KneeTorque = Annotated[
    float,
    Field(ge=TORQUE_LIMIT_RANGE_NM[0], le=TORQUE_LIMIT_RANGE_NM[1],
          description="the device's knee motor peak torque, N m"),
]  # fmt: skip


class Weights(Strict):
    """The cost's weights: w1 falls, w2 crutches, w3 trunk pitch variance, w4 joint work (the
    per-metre cost's only). All of them or none (the cost form's default, ``default_weights``):
    one given alone would leave the others silently at their defaults. w4 is required with the
    per-metre cost and must be left out (or 0) with eq. (7)."""

    w1: Weight
    w2: Weight
    w3: Weight
    w4: Annotated[float, Field(ge=0.0, le=MAX_WEIGHT)] | None = None

    @model_validator(mode="after")
    def _not_all_zero(self) -> Weights:
        if self.w1 + self.w2 + self.w3 + (self.w4 or 0.0) <= 0:
            raise ValueError("weights w1, w2, w3, w4 must not all be zero")
        return self


CostFormField = Annotated[
    CostForm,
    Field(description="per_metre (the default): falls, crutch impulse, pitch variance and "
          "joint work per metre walked; normalised or paper: eq. (7)"),
]  # fmt: skip


class Costed(Strict):
    """A request rated by a cost: its form and weights (None: the form's default)."""

    cost_form: CostFormField = DEFAULT_COST_FORM
    weights: Weights | None = None

    @field_validator("weights")
    @classmethod
    def _weights_fit_the_form(cls, weights: Weights | None, info: ValidationInfo) -> Weights | None:
        # (cost_form is declared first: it is checked, and in info.data, before the weights)
        if "cost_form" in info.data:
            check_weights(weights, info.data["cost_form"])
        return weights


def check_weights(weights: Weights | None, form: CostForm) -> None:
    """Refuse weights that do not fit the cost ``form`` (ValueError, naming the field)."""
    if weights is None:
        return
    if form == "per_metre" and weights.w4 is None:
        raise ValueError(
            "w4 (joint work) is required with the per-metre cost (0 leaves the term out)"
        )
    if form != "per_metre" and weights.w4:
        raise ValueError(
            f"w4 (joint work) is a term of the per-metre cost only; eq. (7) ({form}) "
            f"has none, got {weights.w4:g}"
        )


class EpisodeParams(Costed):
    """One episode's gait and terrain: [k, t] of eq. (1) or a fixed step, the slope, N."""

    k: K = DOCUMENTED_GAIT[0]
    t: T = DOCUMENTED_GAIT[1]
    slope_deg: Slope = 12.0
    n_steps: Annotated[int, Field(ge=1, le=MAX_VIEWED_STEPS)] = 6
    fixed_step_m: FixedStep | None = None
    hip_torque_nm: HipTorque = DEFAULT_DEVICE.hip_torque_nm
    knee_torque_nm: KneeTorque = DEFAULT_DEVICE.knee_torque_nm


DEFAULT_PERTURBATION = Perturbation()
"""Issue 24's perturbation: crutch placement 1 cm SD, slope +-2 deg, friction 0.7-0.9, mass
+-10 %."""
Friction = Annotated[float, Field(ge=FRICTION_RANGE[0], le=FRICTION_RANGE[1])]


class PerturbationParams(Strict):
    """How far the perturbed episodes of a certification or of a robust job (``LearnParams``)
    may be from the planned one
    (``models/perturbation.py``); each part 0 (or ``friction_range`` null: the planned 0.9)
    leaves it unperturbed, but not every part."""

    crutch_sd_m: Annotated[
        float, Field(ge=0.0, le=MAX_CRUTCH_JITTER_M, description="SD of crutch placement, m")
    ] = DEFAULT_PERTURBATION.crutch_sd_m
    slope_error_deg: Annotated[
        float,
        Field(ge=0.0, le=MAX_SLOPE_ERROR_DEG,
              description="the true slope is the planned one plus a uniform error within "
              "+- this, degrees"),
    ] = DEFAULT_PERTURBATION.slope_error_deg  # fmt: skip
    # A list of two, not a tuple: strict validation takes no JSON array for a tuple.
    friction_range: Annotated[
        list[Friction] | None,
        Field(min_length=2, max_length=2,
              description="[lowest, highest] friction coefficient, uniform; null: the planned"),
    ] = list(DEFAULT_FRICTION_RANGE)  # fmt: skip
    mass_error: Annotated[
        float,
        Field(ge=0.0, lt=MAX_MASS_ERROR,
              description="the patient's mass times a uniform factor within 1 +- this"),
    ] = DEFAULT_PERTURBATION.mass_error  # fmt: skip

    @field_validator("friction_range")
    @classmethod
    def _lowest_first(cls, value: list[float] | None) -> list[float] | None:
        if value is not None and value[0] > value[1]:
            raise ValueError(f"the lowest friction first: {value[0]} > {value[1]}")
        return value


class LearnParams(Costed):
    """A PI^2 job: the start [k0, t0], the episode every rollout walks and PI^2's settings."""

    k0: K
    t0: T
    slope_deg: Slope = 12.0
    n_steps: Annotated[int, Field(ge=1, le=MAX_EPISODE_STEPS)] = 6
    n_rollouts: Annotated[int, Field(ge=ROLLOUTS_RANGE[0], le=ROLLOUTS_RANGE[1])] = 5
    n_updates: Annotated[int, Field(ge=1, le=MAX_UPDATES)] = 20
    # A list of two, not a tuple: strict validation takes no JSON array for a tuple.
    sigma: Annotated[
        list[Annotated[float, Field(ge=0.0, le=MAX_SIGMA)]],
        Field(min_length=2, max_length=2, description="exploration SD of [k, t]"),
    ] = [0.25, 0.09]
    lam: Annotated[float, Field(gt=0.0, le=MAX_LAMBDA, description="PI^2 temperature")] = 0.1
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    hip_torque_nm: HipTorque = DEFAULT_DEVICE.hip_torque_nm
    knee_torque_nm: KneeTorque = DEFAULT_DEVICE.knee_torque_nm
    robust_runs: Annotated[
        int,
        Field(ge=1, le=MAX_ROBUST_RUNS,
              description="perturbed episodes that rate each candidate gait, the same worlds "
              "for every candidate of an update; 1: one noise-free episode (the paper's)"),
    ] = ROBUST_RUNS  # fmt: skip
    risk: Annotated[
        Risk, Field(description="how the runs rate a candidate: their mean, or cvar (the mean "
                    "of the worst fifth)")
    ] = "mean"  # fmt: skip
    perturbation: PerturbationParams = PerturbationParams()
    certify_runs: Annotated[
        int,
        Field(ge=0, le=MAX_RUNS,
              description="perturbed 10-step episodes that certify the result (95 % must walk "
              "all 10); 0: none"),
    ] = CERTIFY_RUNS  # fmt: skip

    @field_validator("risk")
    @classmethod
    def _cvar_of_runs(cls, risk: str, info: ValidationInfo) -> str:
        if risk == "cvar" and info.data.get("robust_runs") == 1:
            raise ValueError("cvar needs robust_runs of 2 or more: one run is its own CVaR")
        return risk

    @model_validator(mode="after")
    def _perturbation_walked(self) -> LearnParams:
        # a setting that would change nothing is refused, not ignored
        if (
            "perturbation" in self.model_fields_set
            and self.robust_runs == 1
            and self.certify_runs == 0
        ):
            raise ValueError(
                "perturbation: with robust_runs 1 and certify_runs 0 the job walks no "
                "perturbed episode"
            )
        return self


class CertificationParams(Strict):
    """A certification: the gait ([k, t] of eq. (1)), its slope and N, the device, and how many
    perturbed runs from which seed, perturbed how."""

    k: K = DOCUMENTED_GAIT[0]
    t: T = DOCUMENTED_GAIT[1]
    slope_deg: Slope
    n_steps: Annotated[int, Field(ge=1, le=MAX_EPISODE_STEPS)] = CERTIFICATION_STEPS
    hip_torque_nm: HipTorque = DEFAULT_DEVICE.hip_torque_nm
    knee_torque_nm: KneeTorque = DEFAULT_DEVICE.knee_torque_nm
    runs: Annotated[int, Field(ge=1, le=MAX_RUNS, description="perturbed episodes")] = DEFAULT_RUNS
    seed: Annotated[
        int, Field(ge=0, le=MAX_SEED, description="the first run's seed; run i walks seed + i")
    ] = 0
    perturbation: PerturbationParams = PerturbationParams()


def cost_weights(weights: Weights | None, form: CostForm = DEFAULT_COST_FORM) -> CostWeights:
    """The cost weights a request asks for: its own, or the form's default if it gives none."""
    if weights is None:
        return default_weights(form)
    return CostWeights(weights.w1, weights.w2, weights.w3, weights.w4 or 0.0)


def device(params: EpisodeParams | LearnParams) -> Exoskeleton:
    """The device a request walks in: the default one's masses, its motors' torque limits."""
    return Exoskeleton(hip_torque_nm=params.hip_torque_nm, knee_torque_nm=params.knee_torque_nm)


def episode_spec(
    params: EpisodeParams,
    patient: Patient,
    *,
    seed: int = 0,
    crutch_jitter_m: float = 0.0,
    record: bool = False,
) -> EpisodeSpec:
    """The episode ``params`` ask for, walked by ``patient`` (``ValueError`` if out of range)."""
    return EpisodeSpec(
        k=params.k,
        t=params.t,
        slope_deg=params.slope_deg,
        n_steps=params.n_steps,
        fixed_step_m=params.fixed_step_m,
        patient=patient,
        exoskeleton=device(params),
        weights=cost_weights(params.weights, params.cost_form),
        cost_form=params.cost_form,
        seed=seed,
        crutch_jitter_m=crutch_jitter_m,
        record=record,
    )


def learn_spec(params: LearnParams, patient: Patient) -> LearnSpec:
    """The learning job ``params`` ask for, for ``patient`` (``ValueError`` if out of range)."""
    return LearnSpec(
        k0=params.k0,
        t0=params.t0,
        slope_deg=params.slope_deg,
        n_steps=params.n_steps,
        n_rollouts=params.n_rollouts,
        n_updates=params.n_updates,
        sigma=(params.sigma[0], params.sigma[1]),
        lam=params.lam,
        weights=cost_weights(params.weights, params.cost_form),
        cost_form=params.cost_form,
        patient=patient,
        exoskeleton=device(params),
        seed=params.seed,
        robust_runs=params.robust_runs,
        risk=params.risk,
        perturbation=perturbation(params.perturbation),
        certify_runs=params.certify_runs,
    )


def perturbation(params: PerturbationParams) -> Perturbation:
    """The perturbation a request asks for."""
    friction = params.friction_range
    return Perturbation(
        crutch_sd_m=params.crutch_sd_m,
        slope_error_deg=params.slope_error_deg,
        friction_range=None if friction is None else (friction[0], friction[1]),
        mass_error=params.mass_error,
    )


CERTIFICATION_FIELD_OF = {
    "first_seed": "seed",
    "runs": "runs",
    "perturbation": "perturbation",
    "mass_error": "perturbation.mass_error",
}
"""The request field a ``ValueError`` of ``certification_check`` is about, by the science's
name that starts its message (the seeds past ``MAX_SEED``, a mass error past the patient
range for this patient, a perturbation of nothing)."""


def certification_check(params: CertificationParams, patient: Patient) -> CertificationCheck:
    """The certification ``params`` ask for, of ``patient`` (``ValueError`` if out of range,
    its message starting with a name of ``CERTIFICATION_FIELD_OF``)."""
    gait = params.model_dump(
        include={"k", "t", "slope_deg", "n_steps", "hip_torque_nm", "knee_torque_nm"}
    )
    base = episode_spec(EpisodeParams(**gait), patient)
    return CertificationCheck(base, params.runs, perturbation(params.perturbation), params.seed)
