"""Request and response bodies of the REST API (pydantic): every field bounded.

Unknown fields, NaN and infinities are rejected; a 422 names the field. Bounds follow the
science layer: slopes 0-20 degrees, [k, t] within the clinician limits of ``pi2.py``,
patients within the human range of ``patient.py``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    computed_field,
    field_validator,
)

from exogait.models.cost import DEFAULT_COST_FORM
from exogait.models.limits import MAX_EPISODE_STEPS, MAX_FIXED_STEP_M, MAX_VIEWED_STEPS
from exogait.models.patient import HEIGHT_RANGE_M, MASS_RANGE_KG
from exogait.sessions.audit import ACTIONS as AUDIT_ACTIONS
from exogait.sessions.jobs import best_update
from exogait.sessions.requests import (
    CertificationParams,
    CostFormField,
    EpisodeParams,
    K,
    LearnParams,
    Slope,
    Strict,
    T,
    Weights,
    check_weights,
)

MAX_ID = 2**31 - 1
"""The largest database id (PostgreSQL's integer; SQLite's is larger): a larger one is a 422."""
DatabaseId = Annotated[int, Field(ge=1, le=MAX_ID, description="a database id")]

Mass = Annotated[float, Field(ge=MASS_RANGE_KG[0], le=MASS_RANGE_KG[1], description="kg")]
Height = Annotated[float, Field(ge=HEIGHT_RANGE_M[0], le=HEIGHT_RANGE_M[1], description="m")]
Segment = Annotated[float, Field(ge=0.2, le=0.7, description="measured segment length, m")]
ProfileSteps = Annotated[
    int,
    Field(
        ge=1,
        le=MAX_VIEWED_STEPS,
        description=f"steps N the live view walks for this profile (an API episode or a "
        f"learning job walks at most {MAX_EPISODE_STEPS})",
    ),
]


Code = Annotated[
    str,
    Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9._-]+$", description="pseudonym"),
]


def _no_nul(value: str) -> str:
    # PostgreSQL cannot store U+0000 in text; refused here on SQLite too, alike.
    if "\x00" in value:
        raise ValueError("must not contain NUL characters (U+0000)")
    return value


Notes = Annotated[str, Field(max_length=4000), AfterValidator(_no_nul)]


class PatientCreate(Strict):
    code: Code
    mass_kg: Mass
    height_m: Height
    thigh_length_m: Segment | None = None
    shank_length_m: Segment | None = None
    notes: Notes = ""
    owner_id: Annotated[
        DatabaseId | None,
        Field(description="admins: the clinician the patient is for (default: you)"),
    ] = None


class PatientUpdate(Strict):
    """The fields to change; omitted ones stay. Only a measured segment length can be
    cleared (null: computed from the height again)."""

    code: Code = None  # type: ignore[assignment]
    mass_kg: Mass = None  # type: ignore[assignment]
    height_m: Height = None  # type: ignore[assignment]
    thigh_length_m: Segment | None = None
    shank_length_m: Segment | None = None
    notes: Notes = None  # type: ignore[assignment]
    owner_id: Annotated[
        DatabaseId,
        Field(description="admins: hand the patient (profiles, jobs, episodes) to this user"),
    ] = None  # type: ignore[assignment]


class PatientOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    code: str
    mass_kg: float
    height_m: float
    thigh_length_m: float | None
    shank_length_m: float | None
    notes: str
    owner_id: int
    created_at: datetime
    deleted_at: datetime | None = None


class GaitSettings(Strict):
    n_steps: ProfileSteps = 10
    fixed_step_m: Annotated[float, Field(gt=0.0, le=MAX_FIXED_STEP_M)] | None = None
    cost_form: CostFormField = DEFAULT_COST_FORM


class ProfileCreate(Strict):
    k: K
    t: T
    slope_deg: Slope
    gait: GaitSettings = GaitSettings()
    weights: Weights | None = Field(
        default=None, description="the cost's weights; none: the gait's cost form's default"
    )
    activate: bool = True

    @field_validator("weights")
    @classmethod
    def _weights_fit_the_form(cls, weights: Weights | None, info: ValidationInfo) -> Weights | None:
        # (gait is declared first: it is checked, and in info.data, before the weights)
        if "gait" in info.data:
            check_weights(weights, info.data["gait"].cost_form)
        return weights


Stamp = Annotated[
    str | None,
    Field(
        description="the software that made it (``exogait.sessions.stamp``): exogait's "
        "release, a hash of its science's source, mujoco and numpy; a profile saved from a job "
        "has the job's; null if made before stamps"
    ),
]


class ProfileOut(BaseModel):
    id: int
    patient_id: int
    version: int
    k: float
    t: float
    slope_deg: float
    weights: dict[str, float]
    gait: dict[str, Any]
    job_id: int | None
    created_by: int
    stamp: Stamp
    created_at: datetime
    is_active: bool


class EpisodeRequest(EpisodeParams):
    patient_id: Annotated[
        DatabaseId | None, Field(description="omit for a 75 kg / 1.75 m adult")
    ] = None
    n_steps: Annotated[int, Field(ge=1, le=MAX_EPISODE_STEPS)] = 6


class CertificationRequest(CertificationParams):
    patient_id: Annotated[
        DatabaseId | None, Field(description="omit for a 75 kg / 1.75 m adult")
    ] = None


class PerturbationOut(BaseModel):
    crutch_sd_m: float
    slope_error_deg: float
    friction_range: list[float] | None
    mass_error: float


class SeedsOut(BaseModel):
    first: int
    last: int


class CertificationOut(BaseModel):
    """A certification (``models/certification.py``): ``walked`` of ``runs`` perturbed
    episodes walked all ``n_steps`` steps."""

    walked: int
    runs: int
    interval: list[float] = Field(
        description="the Wilson score 95 % interval of walked / runs: [low, high] fractions"
    )
    n_steps: int
    k: float | None
    t: float | None
    fixed_step_m: float | None
    slope_deg: float = Field(description="the planned slope, degrees")
    perturbation: PerturbationOut
    seeds: SeedsOut = Field(description="run i walked seed first + i")
    stamp: str


class JobCreate(LearnParams):
    patient_id: DatabaseId


JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled", "interrupted"]
"""The stored statuses (``sessions.tables.JOB_STATUSES``; a test keeps the two the same)."""


class JobOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    status: JobStatus
    patient_id: int | None
    spec: dict[str, Any]
    history: list[dict[str, Any]]
    """One record per completed update."""
    result: dict[str, Any] | None
    error: str | None
    stamp: Stamp
    created_at: datetime
    started_at: datetime | None = None
    """When the job first ran (a resumed job keeps it)."""
    finished_at: datetime | None = None
    cancel_requested: bool = False
    """True while a running job has been cancelled and is finishing its update in progress."""

    @computed_field(  # type: ignore[prop-decorator]
        description="the update whose evaluation cost least so far ({update, theta, "
        "evaluation}): what /profile saves from a cancelled or interrupted job, the result's "
        "update for a succeeded one; null before the first update, or in a listing without "
        "histories"
    )
    @property
    def best(self) -> dict[str, Any] | None:
        update = best_update(self.history)
        if update is None:
            return None
        return {"update": update["index"], "theta": update["theta"],
                "evaluation": update["evaluation"]}  # fmt: skip


class JobListed(JobOut):
    """A job in ``GET /jobs``: its history is null there with ``?history=false``."""

    history: list[dict[str, Any]] | None  # type: ignore[assignment]


class JobSaveProfile(Strict):
    activate: bool = True


class EpisodeOut(BaseModel):
    """A stored episode: what was walked (``EpisodeSpec``) and its metrics."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    patient_id: int | None
    spec: dict[str, Any]
    metrics: dict[str, Any]
    stamp: Stamp
    created_at: datetime


AuditEntity = Literal["patient", "profile", "user"]
"""What the audit log is about (``sessions.tables.AUDIT_ENTITIES``; a test keeps them equal)."""


class AuditOut(BaseModel):
    """Who did what to which patient, profile or user account, when, from what to what."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    actor_id: int | None = Field(
        description="the acting user; null for an account change made by `exogait users` on "
        "the server's machine"
    )
    at: datetime
    entity: AuditEntity
    entity_id: int
    action: str = Field(description=f"one of {', '.join(AUDIT_ACTIONS)}")
    old: dict[str, Any] | None
    new: dict[str, Any] | None


class ErrorOut(BaseModel):
    """Every error but a 422: what went wrong, in a sentence."""

    detail: str


class FieldError(BaseModel):
    field: str = Field(description="the field at fault, dotted (``weights.w1``); may be empty")
    message: str
    type: str


class ValidationErrorOut(BaseModel):
    """A 422: one entry per field at fault."""

    detail: list[FieldError]
