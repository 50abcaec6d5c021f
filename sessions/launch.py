"""Starting and resuming learning jobs: the record in the database and the place in the queue,
together. Used by the REST API and the live view alike."""

from __future__ import annotations

from exogait.models.learning import LearnSpec
from exogait.sessions import jobs as job_store
from exogait.sessions.db import Database
from exogait.sessions.errors import Conflict
from exogait.sessions.queue import JobQueue, QueueFull, Stopped
from exogait.sessions.tables import Job, User


def launch(db: Database, queue: JobQueue, user: User, spec: LearnSpec, patient_id: int) -> Job:
    """Record a new learning job of ``user`` for a patient and queue it; ``QueueFull`` if the
    queue has no room (the job is then recorded as cancelled). Used by the REST API and the
    live view alike."""
    if queue.stopping:
        raise Stopped()
    if queue.queued() >= queue.maxsize:
        raise QueueFull()
    job = job_store.create_job(db, user, spec, patient_id=patient_id)
    try:
        queue.submit(job.id, spec)
    except (QueueFull, Stopped):
        job_store.set_status(db, job.id, "cancelled")
        raise
    return job


RESUMABLE = ("interrupted", "cancelled", "failed")
"""The statuses from which a job continues from its last completed update."""


def resume(db: Database, queue: JobQueue, job: Job) -> Job:
    """Queue a stopped job again, from the checkpoint of its last completed update. Used by
    the REST API and the live view alike.

    ``Conflict`` if it is not stopped (or was made by another version of the science, see
    ``sessions.jobs.set_status``); ``QueueFull`` if the queue has no room (the job then stays
    as it was).
    """
    job = job_store.load_job(db, job.id)  # as it is now (the caller's copy may be old)
    if job.status not in RESUMABLE:
        state = "has succeeded" if job.status == "succeeded" else f"is {job.status}"
        raise Conflict(f"job {job.id} {state}; nothing to resume")
    if queue.stopping:
        raise Stopped()
    if queue.queued() >= queue.maxsize:
        raise QueueFull()
    before, error = job.status, job.error
    job = job_store.set_status(db, job.id, "queued")
    try:
        queue.submit(job.id, LearnSpec.from_dict(job.spec), checkpoint=job.checkpoint)
    except (QueueFull, Stopped):  # since the checks above: the job stays as it was
        job_store.set_status(db, job.id, before, error=error)
        raise
    return job
