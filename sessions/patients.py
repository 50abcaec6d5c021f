"""Patients: create, list, get, update, soft delete; every change has an audit row.

Visibility: a clinician sees only the patients they own, an admin sees all. A patient the
actor may not see is reported exactly like one that does not exist (``None`` or ``NotFound``),
so the API answers 404 for both. Soft-deleted patients keep their row (and their profiles,
jobs and episodes) but are left out of ``list_patients`` and ``get_patient`` unless asked for.

Body measurements are checked with ``exogait.models.patient.Patient``'s human ranges.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import ColumnElement, func, or_, select, true, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from exogait.models.patient import Patient as Body
from exogait.sessions import audit, validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Conflict, Forbidden, Invalid, NotFound
from exogait.sessions.tables import Episode, Job, Patient, User, utcnow

FIELDS = ("code", "mass_kg", "height_m", "thigh_length_m", "shank_length_m", "notes")
"""The fields ``update_patient`` may change."""


def snapshot(patient: Patient) -> dict[str, Any]:
    """The audited values of a patient."""
    return {
        "owner_id": patient.owner_id,
        "code": patient.code,
        "mass_kg": patient.mass_kg,
        "height_m": patient.height_m,
        "thigh_length_m": patient.thigh_length_m,
        "shank_length_m": patient.shank_length_m,
        "notes": patient.notes,
        "deleted_at": None if patient.deleted_at is None else patient.deleted_at.isoformat(),
    }


def _checked(fields: dict[str, Any]) -> dict[str, Any]:
    """Validated copies of patient fields (all of ``FIELDS`` present)."""
    out = {
        "code": validate.slug("code", fields["code"]),
        "mass_kg": validate.number("mass_kg", fields["mass_kg"]),
        "height_m": validate.number("height_m", fields["height_m"]),
        "notes": validate.text("notes", fields["notes"]),
    }
    for name in ("thigh_length_m", "shank_length_m"):
        value = fields[name]
        out[name] = None if value is None else validate.number(name, value)
    try:
        Body(
            mass_kg=out["mass_kg"],
            height_m=out["height_m"],
            thigh_length_m=out["thigh_length_m"],
            shank_length_m=out["shank_length_m"],
        )
    except ValueError as exc:
        raise validate.model_error(exc) from None
    return out


def visible(actor: User, patient: Patient | None) -> bool:
    return patient is not None and (actor.is_admin or patient.owner_id == actor.id)


def record_visible(session: Session, actor: User, owner_id: int, patient_id: int | None) -> bool:
    """Whether ``actor`` may see a record made for a patient (a job, an episode): an admin,
    whoever made it, and the patient's clinician (a job an admin ran on their patient)."""
    if actor.is_admin or owner_id == actor.id:
        return True
    return patient_id is not None and visible(actor, session.get(Patient, patient_id))


def get_record(db: Database, actor: User, table: Any, name: str, record_id: int) -> Any | None:
    """The row ``record_id`` of ``table`` (``Job``, ``Episode``) if ``actor`` may see it
    (``record_visible``), else None; ``name`` is the id's argument name for its check."""
    validate.actor(actor)
    validate.identifier(name, record_id)
    with db.read() as session:
        row = session.get(table, record_id)
        if row is None or not record_visible(session, actor, row.owner_id, row.patient_id):
            return None
    return row


def records_visible(actor: User, table: Any) -> ColumnElement[bool]:
    """``record_visible`` as a condition on the rows of ``table`` (``Job``, ``Episode``)."""
    if actor.is_admin:
        return true()
    theirs = select(Patient.id).where(Patient.owner_id == actor.id)
    return or_(table.owner_id == actor.id, table.patient_id.in_(theirs))


def find(
    session: Session,
    actor: User,
    patient_id: int,
    *,
    include_deleted: bool = False,
    lock: bool = False,
) -> Patient | None:
    """The patient if the actor may see it (and it is not deleted, unless asked), else None."""
    validate.identifier("patient_id", patient_id)
    query = select(Patient).where(Patient.id == patient_id)
    if lock:
        query = query.with_for_update()
    patient = session.scalar(query)
    if not visible(actor, patient):
        return None
    assert patient is not None
    if patient.deleted and not include_deleted:
        return None
    return patient


def require(session: Session, actor: User, patient_id: int, *, lock: bool = False) -> Patient:
    """The live patient the actor may see; ``NotFound`` otherwise (saying if it was deleted)."""
    patient = find(session, actor, patient_id, include_deleted=True, lock=lock)
    if patient is None:
        raise NotFound(f"no patient {patient_id}")
    if patient.deleted:
        raise NotFound(f"patient {patient_id} was deleted")
    return patient


def _code_taken(session: Session, owner_id: int, code: str, *, other_than: int | None) -> bool:
    """Whether the clinician has a patient of this code already, case aside ("x-1" beside
    "X-1" is one pseudonym typed twice, and easily mistaken for the other)."""
    query = select(Patient.id).where(
        Patient.owner_id == owner_id, func.lower(Patient.code) == code.lower()
    )
    if other_than is not None:
        query = query.where(Patient.id != other_than)
    return session.scalar(query) is not None


def _check_new_owner(session: Session, owner_id: int) -> None:
    owner = session.get(User, owner_id)
    # A field of the request, not the resource it names: 422 for both, naming owner_id.
    if owner is None:
        raise Invalid(f"owner_id must be an existing user: there is no user {owner_id}")
    if owner.revoked_at is not None:
        raise Invalid(f"owner_id must be an active user: {owner.name!r} is revoked and could "
                      "not see the patient")  # fmt: skip


def _duplicate(code: str, whose: str) -> Conflict:
    return Conflict(f"patient code {code!r} is already used by {whose} (maybe deleted)")


def _whose(session: Session, actor: User, owner_id: int) -> str:
    """The clinician a code clash is with: the actor, or (an admin acting for someone) the
    one named, whose codes the new one met."""
    if owner_id == actor.id:
        return "this clinician"
    owner = session.get(User, owner_id)
    return f"clinician {owner.name!r}" if owner is not None else f"user {owner_id}"


def _raced(db: Database, actor: User, owner_id: int, code: str) -> Conflict:
    """The clash a concurrent write caused, found by the database's unique index after the
    check passed: named like the one the check finds, read anew (the write was rolled back)."""
    with db.read() as session:
        return _duplicate(code, _whose(session, actor, owner_id))


def create_patient(
    db: Database,
    actor: User,
    *,
    code: str,
    mass_kg: float,
    height_m: float,
    thigh_length_m: float | None = None,
    shank_length_m: float | None = None,
    notes: str = "",
    owner_id: int | None = None,
) -> Patient:
    """Add a patient owned by the actor (an admin may name another ``owner_id``)."""
    validate.actor(actor)
    fields = _checked(
        {
            "code": code,
            "mass_kg": mass_kg,
            "height_m": height_m,
            "thigh_length_m": thigh_length_m,
            "shank_length_m": shank_length_m,
            "notes": notes,
        }
    )
    owner = actor.id if owner_id is None else validate.identifier("owner_id", owner_id)
    if owner != actor.id and not actor.is_admin:
        raise Forbidden("only an admin may create a patient for another user")
    try:
        with db.write() as session:
            if owner != actor.id:
                _check_new_owner(session, owner)
            if _code_taken(session, owner, fields["code"], other_than=None):
                raise _duplicate(fields["code"], _whose(session, actor, owner))
            patient = Patient(owner_id=owner, created_at=utcnow(), deleted_at=None, **fields)
            session.add(patient)
            session.flush()
            audit.record(session, actor, "patient", patient.id, "create", None, snapshot(patient))
    except IntegrityError:  # a concurrent create with the same code
        raise _raced(db, actor, owner, fields["code"]) from None
    return patient


def list_patients(
    db: Database,
    actor: User,
    *,
    include_deleted: bool = False,
    after_id: int | None = None,
    limit: int | None = None,
) -> list[Patient]:
    """The actor's patients (an admin: everyone's), oldest first; a page of them with
    ``after_id`` (those with a larger id) and ``limit``."""
    validate.actor(actor)
    query = select(Patient).order_by(Patient.id)
    if not actor.is_admin:
        query = query.where(Patient.owner_id == actor.id)
    if not include_deleted:
        query = query.where(Patient.deleted_at.is_(None))
    query = validate.paged(query, Patient.id, after_id, limit)
    with db.read() as session:
        return list(session.scalars(query))


def get_patient(
    db: Database, actor: User, patient_id: int, *, include_deleted: bool = False
) -> Patient | None:
    """The patient, or None if it does not exist, is not the actor's, or is deleted."""
    validate.actor(actor)
    with db.read() as session:
        return find(session, actor, patient_id, include_deleted=include_deleted)


def update_patient(
    db: Database, actor: User, patient_id: int, *, owner_id: int | None = None, **changes: Any
) -> Patient:
    """Change some of ``FIELDS``; the audit row holds the old and new value of each change.

    Fields given with their current value are not changes; if nothing changes, nothing is
    written. ``thigh_length_m=None`` (or shank) clears a measured length. ``owner_id`` (admins
    only) hands the patient, with its profiles, jobs and episodes, to another clinician (e.g.
    when its clinician leaves), in the same transaction as the other changes.
    """
    validate.actor(actor)
    unknown = sorted(set(changes) - set(FIELDS))
    if unknown:
        raise Invalid(f"unknown patient field(s) {', '.join(unknown)}; allowed: {FIELDS}")
    if not changes and owner_id is None:
        raise Invalid(f"no field to update; allowed: {', '.join(FIELDS)}, owner_id (admins)")
    if owner_id is not None:
        validate.identifier("owner_id", owner_id)
        if not actor.is_admin:
            raise Forbidden("only an admin may hand a patient to another user")
    try:
        with db.write() as session:
            patient = require(session, actor, patient_id, lock=True)
            current = {name: getattr(patient, name) for name in FIELDS}
            fields = _checked({**current, **changes})
            changed = [name for name in FIELDS if fields[name] != current[name]]
            old, new = {n: current[n] for n in changed}, {n: fields[n] for n in changed}
            owner = patient.owner_id
            if owner_id is not None and owner_id != owner:
                _check_new_owner(session, owner_id)
                old["owner_id"], new["owner_id"] = owner, owner_id
                owner = owner_id
            if not new:
                return patient
            if ("code" in changed or "owner_id" in new) and _code_taken(
                session, owner, fields["code"], other_than=patient.id
            ):
                raise _duplicate(fields["code"], _whose(session, actor, owner))
            previous_owner = patient.owner_id
            # Code and owner change together: flushed apart (the updates below flush what is
            # set before them), the new code would meet the old owner's codes.
            for name in changed:
                setattr(patient, name, fields[name])
            patient.owner_id = owner
            if owner != previous_owner:
                # What the old clinician ran for the patient goes with it (what an admin ran
                # stays the admin's): they no longer see the patient, nor its jobs' bodies.
                for table in (Job, Episode):
                    session.execute(
                        update(table)
                        .where(table.patient_id == patient.id, table.owner_id == previous_owner)
                        .values(owner_id=owner)
                    )
            session.flush()
            audit.record(session, actor, "patient", patient.id, "update", old, new)
    except IntegrityError:  # a concurrent create or change took the code meanwhile
        raise _raced(db, actor, owner, fields["code"]) from None
    return patient


def delete_patient(db: Database, actor: User, patient_id: int) -> Patient:
    """Soft delete: the row stays (``deleted_at`` set) and is hidden from lists and gets."""
    validate.actor(actor)
    with db.write() as session:
        patient = require(session, actor, patient_id, lock=True)
        old = snapshot(patient)
        patient.deleted_at = utcnow()
        session.flush()
        audit.record(session, actor, "patient", patient.id, "delete", old, snapshot(patient))
    return patient


def restore_patient(db: Database, actor: User, patient_id: int) -> Patient:
    """Undo a soft delete: the patient, with its profiles, is listed and served again.

    ``NotFound`` if the actor may not see it; ``Conflict`` if it is not deleted.
    """
    validate.actor(actor)
    with db.write() as session:
        patient = find(session, actor, patient_id, include_deleted=True, lock=True)
        if patient is None:
            raise NotFound(f"no patient {patient_id}")
        if not patient.deleted:
            raise Conflict(f"patient {patient_id} is not deleted")
        old = snapshot(patient)
        patient.deleted_at = None
        session.flush()
        audit.record(session, actor, "patient", patient.id, "restore", old, snapshot(patient))
    return patient
