"""What a learning job tells and records: its events, its failure text, and where it is kept.

The queue (``queue.py``) streams ``started`` and ``update`` events and records each job's end in
a ``JobStore``; ``DatabaseJobStore`` is that store over ``sessions.jobs``. A stored job's updates
replay as the same events (``replayed_event``).
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

from exogait.models.learning import LearnSpec, UpdateRecord
from exogait.sessions import jobs as job_store
from exogait.sessions.db import Database
from exogait.sessions.errors import DATABASE_UNAVAILABLE, DatabaseGone
from exogait.sessions.runner import WORKER_DIED, UpdateEvent

STOPPING = {
    "type": "end",
    "status": "interrupted",
    "error": "the server is stopping: the job ends after its update in progress, "
    "interrupted (resumable) unless it finished first; its status says which",
}
"""The last event of every stream open when the server stops."""


def started_event(spec: LearnSpec) -> dict[str, Any]:
    """The event of a job leaving the queue to run (streamed live, and in replays)."""
    return {"type": "started", "n_updates": spec.n_updates}


def replayed_event(record: dict[str, Any], spec: LearnSpec, done: bool) -> dict[str, Any]:
    """A stored update as the same ``update`` event a live job streams (no timings)."""
    update = UpdateRecord.from_dict(record)
    event = UpdateEvent.of(update, spec, elapsed_s=None, eta_s=None, done=done, stop_reason=None)
    return {"type": "update", **event.to_dict()}


DATABASE_FAILED = (
    "the database failed or could not be reached during the job (the server's log says why): "
    "resume the job once it is back"
)
"""A job's error when the database failed it: the driver's message names the database's host,
port and name, for the log, not for clinicians; and after its first line come the SQL
statement and its parameters, as long as a checkpoint."""


def failure_text(exc: Exception) -> str:
    """The error message of a job that failed with ``exc``, as stored and streamed."""
    if isinstance(exc, DatabaseGone):
        return exc.public
    if isinstance(exc, DATABASE_UNAVAILABLE):
        return DATABASE_FAILED
    if isinstance(exc, BrokenProcessPool):
        return f"{WORKER_DIED}: resume the job"
    return f"{type(exc).__name__}: {exc}"[: job_store.MAX_ERROR]


class JobStore(Protocol):
    """Where the queue records what happens to a job (implemented over ``sessions``)."""

    def started(self, job_id: int) -> None: ...

    def updated(self, job_id: int, update: dict[str, Any], checkpoint: dict[str, Any]) -> None: ...

    def finished(
        self, job_id: int, status: str, result: dict[str, Any] | None, error: str | None
    ) -> None: ...

    def stored_end(self, job_id: int) -> dict[str, Any]:
        """The job's status, result and error as stored (read when the store refused the
        queue's end)."""
        ...


@dataclass(frozen=True)
class JobEnd:
    """How a job ended, as ``JobStore.finished`` takes it."""

    status: str
    result: dict[str, Any] | None = None
    error: str | None = None


@dataclass
class DatabaseJobStore:
    """The job queue's record keeper, over ``sessions.jobs``."""

    db: Database

    def started(self, job_id: int) -> None:
        job_store.set_status(self.db, job_id, "running")

    def updated(self, job_id: int, update: dict[str, Any], checkpoint: dict[str, Any]) -> None:
        job_store.append_update(self.db, job_id, update, checkpoint)

    def finished(
        self, job_id: int, status: str, result: dict[str, Any] | None, error: str | None
    ) -> None:
        job_store.set_status(self.db, job_id, status, result=result, error=error)

    def stored_end(self, job_id: int) -> dict[str, Any]:
        job = job_store.load_job(self.db, job_id)
        return {"status": job.status, "result": job.result, "error": job.error}
