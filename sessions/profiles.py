"""Profiles: append-only versions of a patient's gait parameters, exactly one active.

Saving creates version n + 1 of the patient; an old version is never changed except for its
``is_active`` flag and never deleted. The first version of a patient must be active; after
that, activating a version deactivates the others in the same transaction (a partial unique
index also forbids two active versions). Audit rows: ``create`` (the new version's values) and
``activate`` (the active version before and after) whenever the active version changes.

Access goes through the patient (``patients.find``): a version of a patient the actor may not
see is reported as missing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from exogait.models.cost import WEIGHT_NAMES, CostWeights
from exogait.models.gait import check_slope
from exogait.models.learning import LearnSpec
from exogait.sessions import audit, jobs, patients, validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Conflict, Invalid, NotFound
from exogait.sessions.stamp import science_stamp
from exogait.sessions.tables import Job, Profile, User, utcnow

Weights = CostWeights | Sequence[float] | Mapping[str, float]

EXPORT_FORMATS = ("csv", "json")


def snapshot(profile: Profile) -> dict[str, Any]:
    """The audited values of a profile version."""
    return {
        "patient_id": profile.patient_id,
        "version": profile.version,
        "k": profile.k,
        "t": profile.t,
        "slope_deg": profile.slope_deg,
        "weights": list(profile.weights),
        "gait": profile.gait,
        "job_id": profile.job_id,
        "is_active": profile.is_active,
    }


def _weights(value: Weights) -> CostWeights:
    if isinstance(value, CostWeights):
        return value
    if isinstance(value, Mapping):
        keys = set(value)
        if keys - set(WEIGHT_NAMES) or not {"w1", "w2", "w3"} <= keys:
            raise Invalid(
                f"weights must have the keys w1, w2, w3 and w4 (w4 may be left out: 0), "
                f"got {sorted(value)}"
            )
        parts = [value[name] for name in WEIGHT_NAMES if name in value]
    elif isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) not in (3, 4):
            raise Invalid(f"weights must be four numbers (w1, w2, w3, w4), got {len(value)}")
        parts = list(value)
    else:
        raise Invalid(f"weights must be CostWeights, (w1, w2, w3, w4) or a mapping, got {value!r}")
    numbers = [validate.number(f"w{i + 1}", x) for i, x in enumerate(parts)]
    try:
        return CostWeights(*numbers, *([0.0] if len(numbers) == 3 else []))
    except ValueError as exc:
        raise validate.model_error(exc) from None


def _gait(value: Mapping[str, Any]) -> dict[str, Any]:
    gait = validate.json_object("gait", value)
    if "n_steps" in gait:
        n = gait["n_steps"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise Invalid(f"gait n_steps must be an integer >= 1, got {n!r}")
    return gait


def _active(session: Session, patient_id: int) -> Profile | None:
    return session.scalar(
        select(Profile).where(Profile.patient_id == patient_id, Profile.is_active.is_(True))
    )


def _make_active(session: Session, patient_id: int, profile_id: int) -> None:
    # deactivate first: the partial unique index allows one active row at any moment
    session.execute(
        update(Profile)
        .where(Profile.patient_id == patient_id, Profile.is_active.is_(True))
        .values(is_active=False)
    )
    session.execute(update(Profile).where(Profile.id == profile_id).values(is_active=True))


def _audit_activation(
    session: Session, actor: User, profile: Profile, previous: Profile | None
) -> None:
    """Record which version was active before ``profile`` and that ``profile`` now is."""
    audit.record(
        session,
        actor,
        "profile",
        profile.id,
        "activate",
        {"active_version": None if previous is None else previous.version},
        {"active_version": profile.version},
    )


def create_version(
    db: Database,
    actor: User,
    patient_id: int,
    *,
    k: float,
    t: float,
    slope_deg: float,
    weights: Weights,
    gait: Mapping[str, Any],
    job_id: int | None = None,
    activate: bool = True,
) -> Profile:
    """Append the next version of the patient's profile (active unless ``activate=False``).

    ``gait`` holds the gait settings (a JSON object, e.g. ``{"n_steps": 6}``); ``job_id`` the
    job that learned the parameters (visible to the actor, of this patient or of none). The
    version's ``stamp`` is its job's, or else this software's (``exogait.sessions.stamp``).
    """
    validate.actor(actor)
    values = {
        "k": validate.number("k", k),
        "t": validate.number("t", t),
        "slope_deg": validate.number("slope_deg", slope_deg),
    }
    try:
        check_slope(values["slope_deg"])
    except ValueError as exc:
        raise validate.model_error(exc) from None
    w = _weights(weights)
    settings = _gait(gait)
    if "cost_form" in settings:
        try:
            w.check_form(settings["cost_form"])
        except ValueError as exc:
            raise validate.model_error(exc) from None
    if not isinstance(activate, bool):
        raise Invalid(f"activate must be a bool, got {activate!r}")
    if job_id is not None:
        validate.identifier("job_id", job_id)
    stamp = science_stamp()
    with db.write() as session:
        patient = patients.require(session, actor, patient_id, lock=True)
        if job_id is not None:
            job = session.get(Job, job_id)
            if job is None or not patients.record_visible(
                session, actor, job.owner_id, job.patient_id
            ):
                raise NotFound(f"no job {job_id}")
            if job.patient_id is not None and job.patient_id != patient.id:
                raise Invalid(f"job {job_id} belongs to patient {job.patient_id}, not {patient.id}")
            stamp = job.stamp  # the parameters are the job's: so is their provenance
            # A second click or a retried request: no duplicate version. The same job with
            # another gait (resumed since, and better now) is a new version.
            saved = session.scalar(
                select(Profile.version).where(
                    Profile.patient_id == patient.id, Profile.job_id == job_id,
                    Profile.k == k, Profile.t == t,
                )
            )  # fmt: skip
            if saved is not None:
                raise Conflict(
                    f"job {job_id} is saved already: profile version {saved} "
                    "(activate that version to use it again)"
                )
        latest = session.scalar(
            select(func.max(Profile.version)).where(Profile.patient_id == patient.id)
        )
        if latest is None and not activate:
            raise Invalid("the first profile version of a patient must be active")
        previous = _active(session, patient.id)
        profile = Profile(
            patient_id=patient.id,
            version=(latest or 0) + 1,
            w1=w.w1,
            w2=w.w2,
            w3=w.w3,
            w4=w.w4,
            gait=settings,
            job_id=job_id,
            created_by=actor.id,
            stamp=stamp,
            created_at=utcnow(),
            is_active=False,
            **values,
        )
        session.add(profile)
        session.flush()
        if activate:
            _make_active(session, patient.id, profile.id)
            session.refresh(profile)
        audit.record(session, actor, "profile", profile.id, "create", None, snapshot(profile))
        if activate:
            _audit_activation(session, actor, profile, previous)
    return profile


def list_versions(
    db: Database, actor: User, patient_id: int, *, include_deleted: bool = False
) -> list[Profile]:
    """Every version of the patient's profile, version 1 first; ``NotFound`` for no patient."""
    validate.actor(actor)
    with db.read() as session:
        patient = patients.find(session, actor, patient_id, include_deleted=include_deleted)
        if patient is None:
            raise NotFound(f"no patient {patient_id}")
        query = select(Profile).where(Profile.patient_id == patient.id).order_by(Profile.version)
        return list(session.scalars(query))


def get_version(
    db: Database, actor: User, patient_id: int, version: int, *, include_deleted: bool = False
) -> Profile | None:
    """Version ``version`` of the patient's profile, or None."""
    validate.actor(actor)
    validate.identifier("version", version)
    with db.read() as session:
        patient = patients.find(session, actor, patient_id, include_deleted=include_deleted)
        if patient is None:
            return None
        return session.scalar(
            select(Profile).where(Profile.patient_id == patient.id, Profile.version == version)
        )


def get_profile(
    db: Database, actor: User, profile_id: int, *, include_deleted: bool = False
) -> Profile | None:
    """A profile version by its own id (``/profiles/{id}/...``), or None."""
    validate.actor(actor)
    validate.identifier("profile_id", profile_id)
    with db.read() as session:
        profile = session.get(Profile, profile_id)
        if profile is None:
            return None
        if patients.find(session, actor, profile.patient_id, include_deleted=include_deleted):
            return profile
        return None


def get_active(db: Database, actor: User, patient_id: int) -> Profile | None:
    """The active version of the patient's profile (None if it has none yet)."""
    validate.actor(actor)
    with db.read() as session:
        patient = patients.find(session, actor, patient_id)
        if patient is None:
            raise NotFound(f"no patient {patient_id}")
        return _active(session, patient.id)


def activate(db: Database, actor: User, patient_id: int, version: int) -> Profile:
    """Make ``version`` the patient's active version (no change if it already is)."""
    validate.actor(actor)
    validate.identifier("version", version)
    with db.write() as session:
        patient = patients.require(session, actor, patient_id, lock=True)
        profile = session.scalar(
            select(Profile).where(Profile.patient_id == patient.id, Profile.version == version)
        )
        if profile is None:
            raise NotFound(f"patient {patient.id} has no profile version {version}")
        previous = _active(session, patient.id)
        if previous is not None and previous.id == profile.id:
            return profile
        _make_active(session, patient.id, profile.id)
        session.refresh(profile)
        _audit_activation(session, actor, profile, previous)
    return profile


def save_job(db: Database, actor: User, job_id: int, *, activate: bool = True) -> Profile:
    """The next profile version from a learning job: its learned [k, t] (the result of a
    finished job, the best evaluated update of one cancelled or interrupted), slope, weights.

    ``NotFound`` if the actor may not see the job; ``Conflict`` unless it succeeded, was run
    for a patient, and its learned gait walked all its steps (a gait that fell is never made
    a patient's profile: it would become the active one, and exportable), or if the job's
    gait is saved already (``create_version``; a job resumed since, with a better gait now,
    saves that as a new version).
    """
    job = jobs.get_job(db, actor, job_id)
    if job is None:
        raise NotFound(f"job {job_id} not found")
    if job.patient_id is None:
        raise Conflict(f"job {job_id} was run for no patient: there is no profile to save it to")
    if job.status == "succeeded" and job.result:
        best = job.result
    elif job.status in ("cancelled", "interrupted") and job.history:
        # Stopped early (a clinician who saw the curves settle): its best evaluated gait so
        # far, by the rule of the result of a finished job (``Learner.result``).
        best = jobs.best_update(job.history)
    else:
        raise Conflict(
            f"job {job_id} is {job.status}: its gait saves once it has succeeded, or "
            "after it was cancelled or interrupted with at least one update done"
        )
    spec = LearnSpec.from_dict(job.spec)
    k, t = best["theta"]
    evaluation = best.get("evaluation") or {}
    if evaluation.get("m", 0) < spec.n_steps:
        why = f" ({evaluation['fall']})" if evaluation.get("fall") else ""
        raise Conflict(
            f"job {job_id}'s learned gait [{k:.4g}, {t:.4g}] walked {evaluation.get('m', 0)} "
            f"of {spec.n_steps} steps{why}: a gait that falls is not saved as a profile"
        )
    return create_version(
        db,
        actor,
        job.patient_id,
        k=k,
        t=t,
        slope_deg=spec.slope_deg,
        weights=spec.weights,
        # the job's certification of this gait travels with it (None: the job certified none)
        gait={
            "n_steps": spec.n_steps,
            "fixed_step_m": None,
            "cost_form": spec.cost_form,
            "certification": best.get("certification"),
        },  # fmt: skip
        job_id=job_id,
        activate=activate,
    )


def record_export(
    db: Database, actor: User, profile_id: int, fmt: str, walked_for: dict[str, Any]
) -> None:
    """Log that the actor took the profile's gait cycle out (as ``fmt``: csv or json), and
    the body it was walked for (``walked_for``: mass, height, segment lengths)."""
    validate.actor(actor)
    validate.identifier("profile_id", profile_id)
    with db.write() as session:
        profile = session.get(Profile, profile_id)
        if profile is None or not patients.find(session, actor, profile.patient_id):
            raise NotFound(f"no profile {profile_id}")
        new = {"format": validate.choice("format", fmt, EXPORT_FORMATS), "stamp": science_stamp(),
               "patient": dict(walked_for)}  # fmt: skip
        audit.record(session, actor, "profile", profile_id, "export", None, new)
