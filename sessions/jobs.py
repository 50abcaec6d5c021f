"""Learning jobs: spec, status, per-update history and the checkpoint to resume from.

Status transitions (anything else raises ``Conflict``)::

    queued      -> running | cancelled | failed (it could not even start, e.g. a bad checkpoint)
                   | interrupted (the server stopped before it started)
    running     -> succeeded | failed | cancelled | interrupted
    interrupted -> queued (resume) | cancelled
    cancelled   -> queued (resume)
    failed      -> queued (resume)
    succeeded   -> (final)

The first ``running`` sets ``started_at`` (a resumed job keeps it); a final status
(succeeded, failed, cancelled, interrupted) sets ``finished_at``; ``queued`` clears
``finished_at``, ``error`` and ``result``.
``succeeded`` needs a ``result``, ``failed`` an ``error``. A job resumes only under the
``stamp`` it was made with (``exogait.sessions.stamp``), unless it has no update yet. A job of a
deleted patient neither resumes nor starts running (``NotFound``, as for a new job of it).

``append_update`` adds one update record to ``history`` and replaces ``checkpoint`` in one
transaction, only while the job is ``running``: history and checkpoint never disagree, even
after a crash. Records must arrive in order (each one's ``index`` is the history length).
``mark_interrupted_on_startup`` turns the jobs a dead server left queued or running into
``interrupted`` (one server per database: call it before the runner starts).

Reading: ``get_job`` / ``list_jobs`` show a job to whoever started it, to the clinician of its
patient (a job an admin ran on their patient) and to an admin (``patients.record_visible``);
``load_job`` is for the runner and has no access check.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session, defer

from exogait.models.learning import LearnSpec
from exogait.sessions import patients, validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Conflict, Invalid, NotFound
from exogait.sessions.stamp import made_by, science_stamp
from exogait.sessions.tables import JOB_KINDS, JOB_STATUSES, Job, Patient, User, utcnow

TRANSITIONS: dict[str, tuple[str, ...]] = {
    "queued": ("running", "cancelled", "failed", "interrupted"),
    "running": ("succeeded", "failed", "cancelled", "interrupted"),
    "interrupted": ("queued", "cancelled"),
    "cancelled": ("queued",),
    "failed": ("queued",),
    "succeeded": (),
}
SERVER_STOPPED = "the server stopped before the job finished"
"""The error of an interrupted job (it can be resumed from its last completed update)."""
FINAL = ("succeeded", "failed", "cancelled", "interrupted")
MAX_ERROR = 10_000


def best_update(
    history: list[dict[str, Any]] | None,
    cost: Callable[[dict[str, Any]], float] = lambda u: u["evaluation"]["cost"],
) -> dict[str, Any] | None:
    """The update whose noise-free evaluation cost least so far, the earliest of equals (the
    rule of a finished job's result, ``Learner.result``): what a stopped job's gait saves
    as. None without an update. ``cost`` reads an update's evaluation cost: a history
    record's by default, or another shape's (the job runner's update events)."""
    return min(history, key=cost) if history else None


def create_job(
    db: Database,
    actor: User,
    spec: LearnSpec,
    *,
    patient_id: int | None = None,
    kind: str = "learn",
) -> Job:
    """A new ``queued`` job owned by the actor, for one of the actor's live patients or none."""
    validate.actor(actor)
    if not isinstance(spec, LearnSpec):
        raise Invalid(f"spec must be a LearnSpec, got {type(spec).__name__}")
    validate.choice("kind", kind, JOB_KINDS)
    spec_dict = validate.json_object("spec", spec.to_dict())
    with db.write() as session:
        if patient_id is not None:
            patients.require(session, actor, patient_id)
        job = Job(
            owner_id=actor.id,
            patient_id=patient_id,
            kind=kind,
            spec=spec_dict,
            status="queued",
            history=[],
            checkpoint=None,
            result=None,
            error=None,
            stamp=science_stamp(),
            created_at=utcnow(),
        )
        session.add(job)
    return job


def get_job(db: Database, actor: User, job_id: int) -> Job | None:
    """The job if the actor may see it (``patients.record_visible``), else None."""
    return patients.get_record(db, actor, Job, "job_id", job_id)


def load_job(db: Database, job_id: int) -> Job:
    """The job, for the runner (no access check); ``NotFound`` if there is none."""
    validate.identifier("job_id", job_id)
    with db.read() as session:
        job = session.get(Job, job_id)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


def list_jobs(
    db: Database,
    actor: User,
    *,
    status: str | None = None,
    patient_id: int | None = None,
    after_id: int | None = None,
    limit: int | None = None,
    history: bool = True,
) -> list[Job]:
    """The jobs the actor may see (``patients.record_visible``), oldest first, optionally
    filtered; a page of them with ``after_id`` (those with a larger id) and ``limit``.

    A listing never reads the checkpoints, and with ``history=False`` not the histories
    either: both grow with every update. Reading a column left out raises
    (``DetachedInstanceError``), never a query behind the caller's back."""
    validate.actor(actor)
    left_out = [Job.checkpoint] if history else [Job.checkpoint, Job.history]
    query = (
        select(Job)
        .options(*(defer(column, raiseload=True) for column in left_out))
        .where(patients.records_visible(actor, Job))
        .order_by(Job.id)
    )
    if status is not None:
        query = query.where(Job.status == validate.choice("status", status, JOB_STATUSES))
    if patient_id is not None:
        query = query.where(Job.patient_id == validate.identifier("patient_id", patient_id))
    query = validate.paged(query, Job.id, after_id, limit)
    with db.read() as session:
        return list(session.scalars(query))


def _locked(session: Session, job_id: int) -> Job:
    job = session.scalar(select(Job).where(Job.id == job_id).with_for_update())
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


def set_status(
    db: Database,
    job_id: int,
    status: str,
    *,
    result: Mapping[str, Any] | None = None,
    error: str | None = None,
) -> Job:
    """Move the job to ``status`` (module docstring for the allowed moves and their data)."""
    validate.identifier("job_id", job_id)
    validate.choice("status", status, JOB_STATUSES)
    if status == "succeeded":
        if result is None:
            raise Invalid("a succeeded job needs a result")
        result = validate.json_object("result", result)
    elif result is not None:
        raise Invalid(f"only a succeeded job has a result, not a {status} one")
    if status == "failed":
        if error is None or not validate.text("error", error, MAX_ERROR).strip():
            raise Invalid("a failed job needs an error message")
    elif error is not None:
        if status not in ("cancelled", "interrupted"):
            raise Invalid(f"a {status} job has no error message")
        validate.text("error", error, MAX_ERROR)
    with db.write() as session:
        patient = None
        if status in ("queued", "running"):
            # A job of a deleted patient neither resumes nor starts: the start catches one
            # that a delete missed (a delete cancels the jobs the queue holds, and a resume
            # commits "queued" before the queue holds it). The patient is locked before the
            # job, in the order a patient's update takes (the patient, then its jobs): the
            # other order could deadlock on PostgreSQL. Its id never changes: read unlocked.
            patient_id = session.scalar(select(Job.patient_id).where(Job.id == job_id))
            if patient_id is not None:
                patient = session.scalar(
                    select(Patient).where(Patient.id == patient_id).with_for_update()
                )
        job = _locked(session, job_id)
        if status not in TRANSITIONS[job.status]:
            allowed = ", ".join(TRANSITIONS[job.status]) or "nothing (it is final)"
            raise Conflict(f"job {job_id} is {job.status}: it can become {allowed}, not {status}")
        if patient is not None and patient.deleted:
            raise NotFound(
                f"patient {patient.id} was deleted: its jobs do not "
                f"{'resume' if status == 'queued' else 'run'} (restore the patient first)"
            )
        if status == "queued" and job.stamp != science_stamp():
            if job.history:
                raise Conflict(
                    f"job {job_id} was made by {made_by(job.stamp)}; this "
                    f"server runs {science_stamp()}: resuming would mix two versions of the "
                    "science in one history. Start a new job from its best [k, t]."
                )
            job.stamp = science_stamp()  # nothing learned yet: it starts afresh, on this one
        now = utcnow()
        job.status = status
        if status == "queued":
            job.finished_at = None
            job.error = None
            job.result = None
        elif status == "running" and job.started_at is None:  # a resumed job keeps its start
            job.started_at = now
        else:
            job.finished_at = now
            job.error = error
            if result is not None:
                job.result = result
    return job


def append_update(
    db: Database,
    job_id: int,
    update_record: Mapping[str, Any],
    checkpoint: Mapping[str, Any],
) -> Job:
    """Append one ``UpdateRecord.to_dict()`` to the history and store the checkpoint with it.

    The job must be ``running``; ``update_record["index"]`` must equal the number of records
    already stored; a checkpoint with a ``history`` list (``Learner.state_dict()``) must hold
    exactly the stored history plus this record.
    """
    validate.identifier("job_id", job_id)
    record = validate.json_object("update", update_record)
    state = validate.json_object("checkpoint", checkpoint)
    index = record.get("index")
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise Invalid(f"update must have an integer index >= 0, got {index!r}")
    with db.write() as session:
        job = _locked(session, job_id)
        if job.status != "running":
            raise Conflict(f"job {job_id} is {job.status}, not running: no update can be added")
        if index != len(job.history):
            raise Conflict(
                f"job {job_id} has {len(job.history)} update(s): the next index is "
                f"{len(job.history)}, got {index}"
            )
        if isinstance(state.get("history"), list) and len(state["history"]) != index + 1:
            raise Invalid(
                f"checkpoint holds {len(state['history'])} update(s), expected {index + 1}"
            )
        job.history = [*job.history, record]  # a new list, so the JSON column is written
        job.checkpoint = state
    return job


def mark_interrupted_on_startup(db: Database) -> list[int]:
    """Turn every queued or running job into ``interrupted``; return their ids.

    Call once when the server starts, before its runner takes any job: the jobs found queued
    or running then were left by a server that died.
    """
    with db.write() as session:
        ids = list(
            session.scalars(
                select(Job.id)
                .where(Job.status.in_(("queued", "running")))
                .order_by(Job.id)
                .with_for_update()
            )
        )
        if ids:
            session.execute(
                update(Job)
                .where(Job.id.in_(ids))
                .values(
                    status="interrupted",
                    finished_at=utcnow(),
                    error=SERVER_STOPPED,
                )
            )
    return ids
