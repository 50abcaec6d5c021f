"""The job queue around the runner: a bounded queue, one worker thread, live event streams.

``JobQueue`` owns one ``EpisodePool`` and runs one learning job at a time on it (every core
goes to that job's episodes). Jobs wait in a bounded queue: ``submit`` raises ``QueueFull``
when it is full, and nothing already queued is dropped. A cancel ends a waiting job at once
(its place is free again) and a running one after its update in progress. Each update is
handed to a ``JobStore`` (the database) before subscribers see it, so an event that was
streamed is also saved. Subscribers get the events, ending with ``None``: in a thread-safe
``queue.Queue`` (``subscribe``) or, for a coroutine, in an ``asyncio.Queue``
(``subscribe_async``), which holds no thread while it waits. When the server stops
(``stop``), the running job ends after its update in progress and it and every queued job
become ``interrupted``, ready to resume. The end of a job that the database cannot take
then (it is down, or went away) is kept and written when it is back (``job_ends.py``): a
cancel taken, or a job's last result, is not lost to an outage.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.learning import LearnSpec
from exogait.sessions.errors import DATABASE_UNAVAILABLE, Conflict
from exogait.sessions.job_ends import KeptEnds
from exogait.sessions.job_events import (
    STOPPING,
    JobEnd,
    JobStore,
    failure_text,
    replayed_event,
    started_event,
)
from exogait.sessions.jobs import SERVER_STOPPED
from exogait.sessions.runner import Cancelled, EpisodePool, LearningJob, UpdateEvent

log = logging.getLogger("exogait.jobs")

DEFAULT_QUEUE_SIZE = 8
CancelOutcome = Literal["cancelled", "requested"]
"""What ``JobQueue.cancel`` did: ended a waiting job, or asked the running one to stop."""


class QueueFull(Exception):
    """The job queue has no room; try again later."""


class Stopped(Exception):
    """The job runner takes no more jobs: its server is stopping, or lost its database to
    another server (which runs the database's jobs now)."""


class _Subscriber(Protocol):
    def put(self, event: dict[str, Any] | None) -> None: ...


class _LoopQueue:
    """Hands events from the job's thread to an ``asyncio.Queue`` on ``loop``."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop
        self.queue: asyncio.Queue[dict[str, Any] | None] = asyncio.Queue()

    def put(self, event: dict[str, Any] | None) -> None:
        with contextlib.suppress(RuntimeError):  # the loop is closed: nobody is listening
            self.loop.call_soon_threadsafe(self.queue.put_nowait, event)


@dataclass
class _Entry:
    job_id: int
    spec: LearnSpec
    checkpoint: dict[str, Any] | None
    job: LearningJob | None = None
    cancelled: bool = False
    cancel_reason: str | None = None  # stored as the cancelled job's error, if given
    claimed: bool = False  # by the worker that runs it, or by a cancel while it waited
    subscribers: list[_Subscriber] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)


class JobQueue:
    """A bounded queue of learning jobs run one after another on a shared pool."""

    def __init__(
        self, store: JobStore, workers: int | None = None, maxsize: int = DEFAULT_QUEUE_SIZE
    ) -> None:
        self.store = store
        self.maxsize = maxsize
        self._pool = EpisodePool(workers, processes=True)
        self._pending: queue.Queue[_Entry | None] = queue.Queue()
        self._entries: dict[int, _Entry] = {}
        self._lock = threading.Lock()
        self._listeners: list[Callable[[int], None]] = []
        self._stopping = False
        self.ends = KeptEnds(store)
        self._thread = threading.Thread(target=self._work, name="exogait-jobs", daemon=True)
        self._thread.start()

    @property
    def workers(self) -> int:
        return self._pool.workers

    def queued(self) -> int:
        """Jobs waiting (not counting the one running, nor those cancelled while waiting)."""
        with self._lock:
            return self._waiting()

    def _waiting(self) -> int:
        return sum(not e.claimed for e in self._entries.values())

    def submit(
        self, job_id: int, spec: LearnSpec, checkpoint: dict[str, Any] | None = None
    ) -> None:
        """Queue a job (or its resumption from ``checkpoint``); ``QueueFull`` if no room,
        ``Stopped`` once ``stop`` was called."""
        with self._lock:
            if self._stopping:
                raise Stopped()
            if self._waiting() >= self.maxsize:
                raise QueueFull()
            entry = _Entry(job_id, spec, checkpoint)
            # A resumed job's stream starts with the updates of its earlier runs, as a
            # running job's does with those so far.
            history = checkpoint["history"] if checkpoint else []
            entry.events = [replayed_event(u, spec, done=False) for u in history]
            self._entries[job_id] = entry
            self._pending.put(entry)
            listeners = list(self._listeners)
        log.info("job %s queued%s", job_id, " (resumed)" if checkpoint else "")
        for listener in listeners:
            try:
                listener(job_id)
            except Exception:  # a viewer's failure must not refuse the job
                log.exception("job listener failed for job %s", job_id)

    def add_listener(self, callback: Callable[[int], None]) -> None:
        """Call ``callback(job_id)`` whenever a job is queued (a new one or a resumption)."""
        with self._lock:
            self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[int], None]) -> None:
        with self._lock:
            if callback in self._listeners:
                self._listeners.remove(callback)

    def walk(self, specs: list[EpisodeSpec]) -> list[EpisodeResult]:
        """Walk a batch of episodes on the queue's pool beside the running job (e.g. a cost
        landscape); the results come back in the order of ``specs``."""
        return self._pool.walk(specs)

    def cancel(self, job_id: int, reason: str | None = None) -> CancelOutcome | None:
        """Cancel a queued or running job; None if this queue does not hold it. ``reason``:
        why, when not its user's own choice (stored as the job's error).

        ``"cancelled"``: the job was waiting and is recorded cancelled (its stream ended)
        before this returns. ``"requested"``: the worker has it; it ends ``cancelled`` after
        its update in progress, or before it starts (``cancelling`` says so until then).
        If the database cannot take the cancel, the job still ends at once and its end is
        recorded when the database is back; a repeated cancel records it now if it can.
        """
        with self._lock:
            entry = self._entries.get(job_id)
            kept = self.ends.kept(job_id) if entry is None else None
            if entry is None and kept is None:
                return None
        if kept is not None:  # it ended while the database was away: record that first
            try:
                self.ends.record(job_id, kept)
            except DATABASE_UNAVAILABLE:
                raise
            except Exception:  # refused: the database holds another end, the caller reads it
                return None
            return "cancelled" if kept.status == "cancelled" else None
        with self._lock:
            entry = self._entries.get(job_id)
            if entry is None:
                return None
            if not entry.cancelled:  # the first cancel says why
                entry.cancel_reason = reason
            entry.cancelled = True
            if entry.job is not None:
                entry.job.cancel()
            waiting = not entry.claimed
            entry.claimed = True
        if not waiting:
            return "requested"
        try:
            self._end_cancelled(entry)
        finally:
            entry.checkpoint = None  # it stays in the worker's queue until its turn: travel light
            entry.events.clear()
        return "cancelled"

    def cancelling(self, job_id: int) -> bool:
        """Whether a cancel of this job was taken and has not yet taken effect."""
        with self._lock:
            entry = self._entries.get(job_id)
            return entry is not None and entry.cancelled

    def active(self, job_id: int) -> bool:
        with self._lock:
            return job_id in self._entries

    def subscribe(self, job_id: int) -> queue.Queue[dict[str, Any] | None] | None:
        """Events of a queued or running job (those so far first), then ``None``; None if
        this queue does not hold the job (finished, or never here)."""
        q: queue.Queue[dict[str, Any] | None] = queue.Queue()
        return q if self._add_subscriber(job_id, q) else None

    def subscribe_async(self, job_id: int) -> asyncio.Queue[dict[str, Any] | None] | None:
        """As ``subscribe``, into an ``asyncio.Queue`` of the running event loop."""
        q = _LoopQueue(asyncio.get_running_loop())
        return q.queue if self._add_subscriber(job_id, q) else None

    def _add_subscriber(self, job_id: int, subscriber: _Subscriber) -> bool:
        with self._lock:
            entry = self._entries.get(job_id)
            if entry is None:
                return False
            for event in entry.events:
                subscriber.put(event)
            if self._stopping:
                subscriber.put(dict(STOPPING))
                subscriber.put(None)
            else:
                entry.subscribers.append(subscriber)
            return True

    def watch(self, job_id: int, callback: Callable[[dict[str, Any]], None]) -> bool:
        """Call ``callback`` from the worker thread with every later event of a job."""
        q = self.subscribe(job_id)
        if q is None:
            return False

        def relay() -> None:
            while (event := q.get()) is not None:
                callback(event)

        threading.Thread(target=relay, daemon=True).start()
        return True

    @property
    def stopping(self) -> bool:
        """Whether ``stop`` was called: the queue takes no more jobs."""
        return self._stopping

    def stop(self) -> None:
        """The server is stopping: the running job ends after its update in progress and
        it and the queued ones become ``interrupted`` (resumable, unlike a cancel); every
        event stream ends now with a ``STOPPING`` end event. Non-blocking, idempotent."""
        with self._lock:
            self._stopping = True
            for entry in self._entries.values():
                if entry.job is not None:
                    entry.job.cancel()
                for q in entry.subscribers:
                    q.put(dict(STOPPING))
                    q.put(None)
                entry.subscribers.clear()

    def close(self) -> None:
        """``stop``, wait for the running job to end; shut the pool down. Job ends the
        database could not take are tried once more; those still unrecorded are logged (the
        next start marks them interrupted, resumable from their last update)."""
        self.stop()
        self._pending.put(None)
        self._thread.join(timeout=60)
        self._pool.close()
        self.ends.close()

    # -- the worker --------------------------------------------------------------------------

    def _publish(self, entry: _Entry, event: dict[str, Any] | None) -> None:
        # Under the lock (a put never blocks): a subscriber sees the events in the order
        # they were made, and none after ``stop`` ended its stream.
        with self._lock:
            if event is not None:
                entry.events.append(event)
            if event is None and self._entries.get(entry.job_id) is entry:
                # (a resumption of the same job may already have its own entry)
                del self._entries[entry.job_id]
            for q in entry.subscribers:
                q.put(event)

    def _work(self) -> None:
        while (entry := self._pending.get()) is not None:
            try:
                self._run(entry)
            except Exception:  # e.g. the database went away: the next job may still run
                log.exception("the runner could not record the end of job %s", entry.job_id)

    def _end(self, entry: _Entry, end: JobEnd) -> None:
        """Record the job's end, or keep it for when the database is back; then stream it.

        An end the store refuses (someone else ended the job meanwhile) is not the job's end:
        the stream then says the status stored and why this one was refused, and the
        ``Conflict`` is re-raised for the log.
        """
        event: dict[str, Any] = {"type": "end", "status": end.status}
        if end.result is not None:
            event["result"] = end.result
        if end.error is not None:
            event["error"] = end.error
        try:
            self.ends.record(entry.job_id, end)
        except DATABASE_UNAVAILABLE:
            log.warning(
                "the database is unreachable: job %s ended %s, recorded when it is back",
                entry.job_id,
                end.status,
            )
        except Conflict as refused:
            why = f"this server's end of the job ({end.status}) was refused: {refused}"
            try:
                stored = self.store.stored_end(entry.job_id)
            except Exception:  # the refusal is still what matters: say so
                event = {"type": "end", "status": end.status,
                         "error": f"{why}; what the database holds could not be read"}  # fmt: skip
            else:
                event = {"type": "end", "status": stored["status"], "error": why}
                if stored["result"] is not None:
                    event["result"] = stored["result"]
            raise
        finally:
            self._publish(entry, event)

    def _interrupted(self, entry: _Entry) -> None:
        self._end(entry, JobEnd("interrupted", error=SERVER_STOPPED))

    def _end_cancelled(self, entry: _Entry) -> None:
        try:
            self._end(entry, JobEnd("cancelled", error=entry.cancel_reason))
        finally:
            self._publish(entry, None)

    def _run(self, entry: _Entry) -> None:
        with self._lock:
            if entry.claimed:  # cancelled by its user while it waited: already recorded
                return
            entry.claimed = True
        job_id = entry.job_id
        latest: dict[str, Any] = {}
        try:
            if self._stopping:
                self._interrupted(entry)
                return

            def checkpoint(state: dict[str, Any]) -> None:
                latest["state"] = state

            def on_update(event: UpdateEvent) -> None:
                # Saved before it is streamed: a client never sees an update that is lost.
                self.store.updated(job_id, latest["state"]["history"][-1], latest["state"])
                self._publish(entry, {"type": "update", **event.to_dict()})

            job = LearningJob(
                entry.spec,
                self._pool,
                checkpoint=entry.checkpoint,
                on_update=on_update,
                on_checkpoint=checkpoint,
            )
            with self._lock:
                entry.job = job
                cancelled_before_start = entry.cancelled
                if self._stopping:
                    job.cancel()
            if cancelled_before_start:  # by its user while the job was being set up
                raise Cancelled()
            self.store.started(job_id)
            log.info("job %s running", job_id)
            self._publish(entry, started_event(entry.spec))
            learner = job.run()
            best = learner.result
            result = {
                "stop_reason": learner.stop_reason,
                "theta": list(best.theta),
                "update": best.index,
                "evaluation": best.to_dict()["evaluation"],
                "updates": len(learner.history) - 1,
                "certification": learner.result_certification,
            }
        except Cancelled:
            if entry.cancelled:  # by its user, even if the server is stopping too
                self._end(entry, JobEnd("cancelled", error=entry.cancel_reason))
            else:
                self._interrupted(entry)
        except Exception as exc:  # a job's failure must not stop the queue
            log.exception("learning job %s failed", job_id)
            self._end(entry, JobEnd("failed", error=failure_text(exc)))
        else:  # (outside the try: a refused record of success is not a failure of the job)
            self._end(entry, JobEnd("succeeded", result=result))
        finally:
            self._publish(entry, None)
