"""The job runner the API queues on (``exogait.sessions.queue.JobQueue``), without HTTP: its
worker processes, a worker that dies, job ends the database refuses or cannot take, and the
races of a cancel, a resume and a stop."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from serving import until

from exogait.models.episode import EpisodeSpec
from exogait.models.learning import LearnSpec
from exogait.sessions import Database, open_database
from exogait.sessions import jobs as job_store
from exogait.sessions import users as user_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.job_ends import RECORD_RETRY_S
from exogait.sessions.job_events import DATABASE_FAILED, DatabaseJobStore
from exogait.sessions.queue import JobQueue
from exogait.sessions.runner import WORKER_DIED

from .helpers import children_of


def test_a_servers_one_worker_is_a_process_of_its_own(db: Database) -> None:
    """With --workers 1 too, episodes never run in the server's own threads (they would hold
    its GIL, and no time limit could stop them)."""
    before = set(children_of(os.getpid()))
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        [result] = queue.walk([EpisodeSpec(n_steps=1, record=False)])
        assert result.m == 1
        new = set(children_of(os.getpid())) - before
        commands = [Path(f"/proc/{pid}/cmdline").read_bytes() for pid in new]
        assert [c for c in commands if b"spawn_main" in c], commands  # the worker, beside
        # multiprocessing's resource tracker
    finally:
        queue.close()


@pytest.mark.slow
def test_a_job_whose_worker_dies_says_so_in_words_and_the_next_one_runs(db: Database) -> None:
    """A worker killed (as the out-of-memory killer would) fails its job with words a clinician
    can act on, not the executor's; the pool starts fresh workers for the next job."""
    user, _ = user_store.create_user(db, "olga", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)
        first = job_store.create_job(db, user, spec)
        queue.submit(first.id, spec)
        until(lambda: job_store.load_job(db, first.id).history, 60, "no update")
        for process in list(queue._pool._executor._processes.values()):
            os.kill(process.pid, signal.SIGKILL)
        until(lambda: job_store.load_job(db, first.id).status == "failed", 60, "it ran on")
        assert job_store.load_job(db, first.id).error == f"{WORKER_DIED}: resume the job"
        after = LearnSpec(n_steps=1, n_rollouts=2, n_updates=1)
        second = job_store.create_job(db, user, after)
        queue.submit(second.id, after)
        until(lambda: job_store.load_job(db, second.id).status == "succeeded", 120, "not run")
    finally:
        queue.close()


@pytest.mark.slow
def test_the_runner_outlives_a_job_whose_end_cannot_be_recorded(db: Database) -> None:
    """Someone else ended the job in the database while it ran: recording its updates and
    then its failure is refused (a Conflict each), and the runner takes the next job."""
    user, _ = user_store.create_user(db, "dana", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        spec = LearnSpec(n_steps=1, n_rollouts=2, n_updates=30)
        first = job_store.create_job(db, user, spec)
        queue.submit(first.id, spec)
        until(lambda: job_store.load_job(db, first.id).status == "running", 60, "it never ran")
        events = queue.subscribe(first.id)
        job_store.set_status(db, first.id, "cancelled")
        second = job_store.create_job(db, user, LearnSpec(n_steps=1, n_rollouts=2, n_updates=1))
        queue.submit(second.id, LearnSpec(n_steps=1, n_rollouts=2, n_updates=1))
        until(
            lambda: job_store.load_job(db, second.id).status == "succeeded",
            120,
            "the runner stopped taking jobs",
        )
        assert job_store.load_job(db, first.id).status == "cancelled"
        # Its stream ends with what the database holds, not with the end it refused.
        got = []
        while (event := events.get(timeout=1)) is not None:
            got.append(event)
        end = got[-1]
        assert (end["type"], end["status"]) == ("end", "cancelled"), got
        assert end["error"].startswith("this server's end of the job (failed) was refused: ")
    finally:
        queue.close()


@pytest.mark.slow
def test_job_ends_the_database_cannot_take_are_recorded_when_it_is_back(
    own_postgres, caplog: pytest.LogCaptureFixture
) -> None:
    """During an outage a waiting job is cancelled (at once, as always: the live view's path)
    and the running job fails on its next update; both ends are written once the database is
    back, the retrying stops, and the runner goes on with the next job."""
    caplog.set_level("INFO", logger="exogait.jobs")
    db = open_database(own_postgres.url.render_as_string(hide_password=False))
    user, _ = user_store.create_user(db, "hal", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)
    try:
        running = job_store.create_job(db, user, spec)
        queue.submit(running.id, spec)
        waiting = job_store.create_job(db, user, spec)
        queue.submit(waiting.id, spec)
        until(lambda: job_store.load_job(db, running.id).history, 60, "no update")
        events = queue.subscribe(running.id)
        assert events is not None
        own_postgres.block()
        assert queue.cancel(waiting.id) == "cancelled"  # taken, though not yet written
        assert queue.subscribe(waiting.id) is None  # its stream has ended
        with pytest.raises(DATABASE_UNAVAILABLE):
            queue.cancel(waiting.id)  # asked again, it tries to write the cancel now
        got = []
        while (event := events.get(timeout=60)) is not None:
            got.append(event)
        assert got[-1]["type"] == "end" and got[-1]["status"] == "failed"
        # In words, without the database's host, port and name that the driver's message has.
        assert got[-1]["error"] == DATABASE_FAILED
        time.sleep(2.5 * RECORD_RETRY_S)  # retried meanwhile, in vain
        own_postgres.unblock()
        until(lambda: not queue.ends.retrying, 30, "the kept ends were not all written")
        said = [r.getMessage() for r in caplog.records if r.name == "exogait.jobs"]
        for job, status in ((running.id, "failed"), (waiting.id, "cancelled")):
            ends = [m for m in said if m.startswith(f"job {job} {status}")]
            assert len(ends) == 1, said  # once, not at every retry
            assert said.count(f"job {job}: its end ({status}) is recorded now") == 1, said
        assert job_store.load_job(db, waiting.id).status == "cancelled"
        ended = job_store.load_job(db, running.id)
        assert (ended.status, ended.error) == ("failed", got[-1]["error"])
        assert 1 <= len(ended.history) < 30  # the updates saved before the outage
        after = LearnSpec(n_steps=1, n_rollouts=2, n_updates=1)
        last = job_store.create_job(db, user, after)
        queue.submit(last.id, after)
        until(
            lambda: job_store.load_job(db, last.id).status == "succeeded",
            120,
            "the runner stopped taking jobs",
        )
    finally:
        queue.close()
        db.close()


@pytest.mark.slow
def test_a_stream_opened_while_the_server_stops_ends_at_once(db: Database) -> None:
    user, _ = user_store.create_user(db, "erin", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        spec = LearnSpec(n_steps=6, n_rollouts=5, n_updates=30)  # seconds per update
        job = job_store.create_job(db, user, spec)
        queue.submit(job.id, spec)
        until(lambda: job_store.load_job(db, job.id).history, 120, "no update")
        waiting = job_store.create_job(db, user, spec)
        queue.submit(waiting.id, spec)
        queue.cancel(waiting.id)  # its user cancelled it while it waited
        queue.stop()
        events = queue.subscribe(job.id)  # the job is still in its update in progress
        assert events is not None
        got = []
        while (event := events.get(timeout=1)) is not None:  # at once, not after the update
            got.append(event)
        assert got[-1]["type"] == "end" and got[-1]["status"] == "interrupted"
        assert [e["type"] for e in got].count("end") == 1
    finally:
        queue.close()
    stored = job_store.load_job(db, job.id)
    assert stored.status == "interrupted" and 1 <= len(stored.history) < 30
    assert job_store.load_job(db, waiting.id).status == "cancelled"  # a cancel stays a cancel


@pytest.mark.slow
def test_a_resume_racing_the_end_of_a_cancel_keeps_its_entry(db: Database) -> None:
    """A job resumed in the moment between its cancel being recorded and its old stream
    ending (another API request) is still held by the queue: cancellable and followable."""
    user, _ = user_store.create_user(db, "fay", "clinician")
    spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)

    class ResumeAtOnce(DatabaseJobStore):
        def finished(self, job_id: int, status: str, result, error) -> None:
            super().finished(job_id, status, result, error)
            if status == "cancelled" and not resumed:
                resumed.append(job_id)
                job_store.set_status(db, job_id, "queued")
                queue.submit(job_id, spec)

    resumed: list[int] = []
    queue = JobQueue(ResumeAtOnce(db), workers=1)
    try:
        blocker = job_store.create_job(db, user, spec)
        queue.submit(blocker.id, spec)
        waiting = job_store.create_job(db, user, spec)
        queue.submit(waiting.id, spec)
        assert queue.cancel(waiting.id)  # recorded at once, and resumed inside that
        assert resumed == [waiting.id] and queue.active(waiting.id)
        assert queue.subscribe(waiting.id) is not None
        assert queue.cancel(blocker.id) and queue.cancel(waiting.id)
    finally:
        queue.close()
    assert job_store.load_job(db, waiting.id).status == "cancelled"


def test_a_cancel_while_the_runner_sets_a_job_up_ends_it_before_it_runs(
    db: Database, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The user's cancel lands after the worker took the job from the queue but before it
    started: the job ends cancelled without running, and the cancel says it was taken."""
    import exogait.sessions.queue as queue_module

    user, _ = user_store.create_user(db, "gus", "clinician")
    spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)
    job = job_store.create_job(db, user, spec)
    outcomes, streams = [], []
    real = queue_module.LearningJob

    def set_up(*args, **kwargs):  # in the worker, after it took the job from the queue
        streams.append(queue.subscribe(job.id))
        outcomes.append(queue.cancel(job.id))
        return real(*args, **kwargs)

    monkeypatch.setattr(queue_module, "LearningJob", set_up)
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        queue.submit(job.id, spec)
        until(lambda: streams, 60, "the worker did not take the job")
        assert streams[0] is not None
        got = []
        while (event := streams[0].get(timeout=60)) is not None:
            got.append(event)
    finally:
        queue.close()
    assert outcomes == ["requested"]
    assert got == [{"type": "end", "status": "cancelled"}]
    stored = job_store.load_job(db, job.id)
    assert (stored.status, stored.started_at, stored.history) == ("cancelled", None, [])
