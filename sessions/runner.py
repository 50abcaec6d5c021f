"""The one learning-job runner, shared by the CLI, the REST API and the live view.

``EpisodePool`` walks batches of episodes on worker processes (all cores by default; in the
calling process for one worker). ``LearningJob`` drives a ``models.learning.Learner`` with it:
one batch per update (the evaluation and the K rollouts run together), an ``UpdateEvent`` to
every subscriber after each update, a checkpoint after each update, cancel between updates and
resume from a checkpoint. Results are gathered in batch order, so a job's history does not
depend on the number of workers.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from typing import Any

from exogait.models.episode import EpisodeResult, EpisodeSpec, run_episode
from exogait.models.learning import Learner, LearnSpec, UpdateRecord

WORKER_DIED = "an episode worker process died (killed, perhaps for lack of memory)"
"""What a walk or a job the pool could not finish says (``BrokenProcessPool``'s own words
are the executor's, which a clinician cannot act on); the pool starts fresh workers."""


def default_workers() -> int:
    """Worker processes for a pool: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _walk(spec: EpisodeSpec) -> EpisodeResult:
    return run_episode(spec)


ORPHAN_CHECK_S = 1.0


def _worker_setup(parent_pid: int) -> None:
    """A worker's initializer: stop signals are its owner's to act on, and it exits when the
    process that started it has gone.

    Ctrl-C at a terminal sends SIGINT to the whole process group, and a service manager's
    stop (systemd's default) SIGTERM to every process of the service: a worker killed by them
    mid-episode broke the pool, so the job in progress failed (or its update was lost) rather
    than end after its update as the owner's own stop does; the owner shuts its pool down.
    A server killed outright (SIGKILL, out of memory) cannot shut its pool down, and its
    workers would otherwise wait for work forever. Polled, because the kernel's parent-death
    signal fires when the starting *thread* ends, and pools are started from threads.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(ORPHAN_CHECK_S)
        os._exit(1)

    threading.Thread(target=watch, name="exogait-orphan-check", daemon=True).start()


class EpisodePool:
    """Walks episodes on ``workers`` processes; one worker walks them in this process unless
    ``processes`` (a server's pool: an episode must not hold its threads, and a worker that
    dies must not take the server with it)."""

    def __init__(self, workers: int | None = None, *, processes: bool = False) -> None:
        workers = default_workers() if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self.in_process = workers == 1 and not processes
        self._executor: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def walk(self, specs: list[EpisodeSpec]) -> list[EpisodeResult]:
        """Walk every spec; the results come back in the order of ``specs``.

        If a worker process dies (killed, out of memory), this batch fails with
        ``BrokenProcessPool`` and the pool starts fresh workers for the next one.
        """
        if self.in_process:
            return [run_episode(s) for s in specs]
        # Two threads may walk at once (a learning job and a cost landscape): the executor
        # takes both batches; only starting and replacing it needs the lock.
        with self._lock:
            if self._executor is None:
                self._executor = self._start()
            executor = self._executor
        try:
            return list(executor.map(_walk, specs))
        except BrokenProcessPool:
            with self._lock:
                if self._executor is executor:
                    # The rest ignore SIGTERM (``_worker_setup``), with which the executor
                    # ends them, and would walk every episode queued to them first.
                    for process in list(getattr(executor, "_processes", {}).values()):
                        with contextlib.suppress(OSError):
                            process.kill()
                    executor.shutdown(cancel_futures=True)
                    self._executor = None
            raise

    def _start(self) -> ProcessPoolExecutor:
        # spawn, not fork: the API server has threads, and a forked child of a threaded
        # process can inherit a held lock.
        return ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_setup,
            initargs=(os.getpid(),),
        )

    def warm_up(self, spec: EpisodeSpec) -> None:
        """Start every worker and let each compile the model once (not part of any timing)."""
        self.walk([spec] * self.workers)

    def close(self) -> None:
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is not None:
            executor.shutdown(cancel_futures=True)

    def __enter__(self) -> EpisodePool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class UpdateEvent:
    """Progress of a learning job after one update (or its end)."""

    index: int
    n_updates: int
    theta: tuple[float, float]
    theta_next: tuple[float, float] | None
    cost: float
    m: int
    n_steps: int
    crutch_load_n: float | None
    pitch_variance_deg2: float | None
    step_length_m: float | None
    elapsed_s: float | None
    eta_s: float | None
    done: bool
    stop_reason: str | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def of(
        cls,
        record: UpdateRecord,
        spec: LearnSpec,
        *,
        elapsed_s: float | None,
        eta_s: float | None,
        done: bool,
        stop_reason: str | None,
    ) -> UpdateEvent:
        """The event of one update record: its evaluation's cost and the paper's metrics."""
        ev = record.evaluation
        return cls(
            index=record.index,
            n_updates=spec.n_updates,
            theta=record.theta,
            theta_next=record.theta_next,
            cost=ev.cost,
            m=ev.m,
            n_steps=spec.n_steps,
            crutch_load_n=ev.crutch_load_n,
            pitch_variance_deg2=ev.pitch_variance_deg2,
            step_length_m=ev.step_length_m,
            elapsed_s=elapsed_s,
            eta_s=eta_s,
            done=done,
            stop_reason=stop_reason,
        )


class Cancelled(Exception):
    """The job was cancelled; its last checkpoint is the state to resume from."""


class LearningJob:
    """One PI^2 learning job over episodes (see the module docstring)."""

    def __init__(
        self,
        spec: LearnSpec,
        pool: EpisodePool,
        checkpoint: dict[str, Any] | None = None,
        on_update: Callable[[UpdateEvent], None] | None = None,
        on_checkpoint: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.learner = Learner.from_state_dict(checkpoint) if checkpoint else Learner(spec)
        if checkpoint and self.learner.spec != spec:
            raise ValueError("checkpoint belongs to a different learning spec")
        self.spec = spec
        self.pool = pool
        self._subscribers: list[Callable[[UpdateEvent], None]] = [on_update] if on_update else []
        self._on_checkpoint = on_checkpoint
        self._cancel = threading.Event()
        self._lock = threading.Lock()

    def subscribe(self, callback: Callable[[UpdateEvent], None]) -> None:
        """Call ``callback`` with every later ``UpdateEvent``."""
        with self._lock:
            self._subscribers.append(callback)

    def cancel(self) -> None:
        """Stop after the update in progress (within one update)."""
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def run(self) -> Learner:
        """Run to the end (converged or update limit); raises ``Cancelled`` if cancelled."""
        learner = self.learner
        start = time.perf_counter()
        done_here = 0
        while not learner.done:
            if self._cancel.is_set():
                raise Cancelled()
            record = learner.tell(self.pool.walk(learner.next_batch()))
            if self._on_checkpoint is not None:
                self._on_checkpoint(learner.state_dict())
            if record is None:  # a certification batch: no update to report
                continue
            done_here += 1
            elapsed = time.perf_counter() - start
            remaining = self.spec.n_updates + 1 - len(learner.history)
            stopped = learner.stop_reason is not None
            eta = None if stopped else elapsed / done_here * max(remaining, 0)
            self._emit(self._event(record, elapsed, eta))
        return learner

    def _event(self, record: UpdateRecord, elapsed: float, eta: float | None) -> UpdateEvent:
        return UpdateEvent.of(
            record,
            self.spec,
            elapsed_s=elapsed,
            eta_s=eta,
            # the learning's last update (a certification may follow: it makes no update)
            done=self.learner.stop_reason is not None,
            stop_reason=self.learner.stop_reason,
        )

    def _emit(self, event: UpdateEvent) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for callback in subscribers:
            callback(event)
