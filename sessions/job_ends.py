"""Job ends the database could not take: kept, retried, and written when it is back.

A job that ends while the database is down (or gone) must not lose its end: a cancel taken,
or a job's last result. ``KeptEnds.record`` writes an end through the queue's ``JobStore``;
one the database cannot take is kept and retried every ``RECORD_RETRY_S`` by a thread of its
own until it is written, and once more when the queue closes. Ends still unwritten then are
logged: the next start marks their jobs interrupted, resumable from their last update.
"""

from __future__ import annotations

import logging
import threading

from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.job_events import JobEnd, JobStore

log = logging.getLogger("exogait.jobs")

RECORD_RETRY_S = 2.0
"""Seconds between attempts to record a job's end while the database cannot be reached."""


class KeptEnds:
    """The ends of jobs written through ``store``, and those it could not take yet."""

    def __init__(self, store: JobStore) -> None:
        self.store = store
        self._kept: dict[int, JobEnd] = {}
        self._lock = threading.Lock()
        self._retrier: threading.Thread | None = None
        self._closed = threading.Event()

    def kept(self, job_id: int) -> JobEnd | None:
        """The end of a job that is waiting for the database, if any."""
        with self._lock:
            return self._kept.get(job_id)

    @property
    def retrying(self) -> bool:
        """Whether kept ends are being retried (a thread runs until all are written)."""
        with self._lock:
            return self._retrier is not None

    def record(self, job_id: int, end: JobEnd) -> None:
        """Record a job's end. If the database cannot be reached, keep the end (retried
        every ``RECORD_RETRY_S``) and re-raise; an end it refuses (``Conflict``: someone
        else ended the job) is dropped and re-raised."""
        retried = self.kept(job_id) is end
        if not retried:  # said once, not at every retry of an outage
            log.info("job %s %s%s", job_id, end.status, f": {end.error}" if end.error else "")
        try:
            self.store.finished(job_id, end.status, end.result, end.error)
            if retried:
                log.info("job %s: its end (%s) is recorded now", job_id, end.status)
        except DATABASE_UNAVAILABLE:
            with self._lock:
                self._kept[job_id] = end
                if self._retrier is None and not self._closed.is_set():
                    self._retrier = threading.Thread(
                        target=self._retry, name="exogait-job-ends", daemon=True
                    )
                    self._retrier.start()
            raise
        except Exception:
            self._drop(job_id, end)
            raise
        self._drop(job_id, end)

    def forget(self) -> None:
        """Write no kept end any more: another server serves the database now and has taken
        these jobs for dead (``interrupted``); a late write would overwrite its own."""
        with self._lock:
            forgotten, self._kept = sorted(self._kept), {}
        if forgotten:
            log.error("the ends of jobs %s are not recorded: another server took them", forgotten)

    def close(self) -> None:
        """Stop retrying and try every kept end once more; log those still unwritten."""
        self._closed.set()
        with self._lock:
            retrier = self._retrier
        if retrier is not None:
            retrier.join(timeout=10)
        self._record_all()
        with self._lock:
            unwritten = sorted(self._kept)
        if unwritten:
            log.error(
                "the database did not take the end of jobs %s; the next start marks them "
                "interrupted",
                unwritten,
            )

    def _drop(self, job_id: int, end: JobEnd) -> None:
        with self._lock:
            if self._kept.get(job_id) is end:
                del self._kept[job_id]

    def _record_all(self) -> bool:
        """Try every kept end once; whether the database took them all."""
        with self._lock:
            kept = list(self._kept.items())
        for job_id, end in kept:
            try:
                self.record(job_id, end)
            except DATABASE_UNAVAILABLE:
                return False
            except Exception:
                log.exception("the database refused the end of job %s", job_id)
        return True

    def _retry(self) -> None:
        while not self._closed.wait(RECORD_RETRY_S):
            if self._record_all():
                with self._lock:
                    if not self._kept:
                        self._retrier = None
                        return
