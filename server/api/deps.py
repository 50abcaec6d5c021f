"""What the routes depend on: the app's running ``State``, the signed-in user, bounded ids,
the lookups that answer 404, and the two checks every ``/api/v1`` route makes first
(``api_router``)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterator
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import TYPE_CHECKING, Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.server.api import schemas
from exogait.server.api.errors import API_ERRORS
from exogait.sessions import Database, open_database, validate
from exogait.sessions import jobs as job_store
from exogait.sessions import patients as patient_store
from exogait.sessions import users as user_store
from exogait.sessions.job_events import DatabaseJobStore
from exogait.sessions.lease import ServerLease
from exogait.sessions.queue import JobQueue
from exogait.sessions.runner import WORKER_DIED
from exogait.sessions.tables import User

if TYPE_CHECKING:
    from exogait.web.live import LiveView

log = logging.getLogger("exogait.api")

PREFIX = "/api/v1"
EPISODE_TIMEOUT_S = 60.0


class State:
    """What the app holds while it runs: the database, the job runner and the live view
    (which shares both)."""

    def __init__(
        self,
        db_url: str | None,
        workers: int | None,
        queue_size: int,
        live_port: int | None,
        lease: ServerLease | None = None,
    ) -> None:
        # Only the one server of a database may take its unfinished jobs for dead.
        self.lease = lease if lease is not None else ServerLease(db_url)
        db: Database | None = None
        jobs: JobQueue | None = None
        try:
            db = open_database(db_url)  # applies the migrations
            self.interrupted = job_store.mark_interrupted_on_startup(db)
            jobs = JobQueue(DatabaseJobStore(db), workers=workers, maxsize=queue_size)
            self.live: LiveView | None = None
            if live_port is not None:
                from exogait.web.live import LiveView

                self.live = LiveView(db, jobs, port=live_port)
        except BaseException:
            if jobs is not None:
                jobs.close()
            if db is not None:
                db.close()
            self.lease.release()
            raise
        self.db, self.jobs = db, jobs
        self.lease_lost: str | None = None  # why this server no longer serves the database
        self.lease.on_lost = self._lease_lost

    def _lease_lost(self, message: str) -> None:
        # Another server now serves this database and takes its jobs for dead: stop taking
        # any (the running one ends after its update in progress), and answer 503 to the API
        # and the live view (``still_serving``), so that clients go to the one that serves.
        log.error("%s; this server runs no more learning jobs until it is restarted", message)
        self.lease_lost = message
        self.jobs.stop()
        self.jobs.ends.forget()

    def stopping(self) -> None:
        """The server was asked to stop: end the running job after its update in progress
        (interrupted, resumable) and end every event stream, so that the server need not
        wait for them (non-blocking; ``close`` does the rest)."""
        self.jobs.stop()

    def close(self) -> None:
        try:
            if self.live is not None:
                self.live.close()
            self.jobs.close()
            self.db.close()
        finally:
            self.lease.release()


def get_state(request: Request) -> State:
    """The app's ``State`` (``app.state.exogait``, where the live view finds it too)."""
    return request.app.state.exogait


StateDep = Annotated[State, Depends(get_state)]
bearer = HTTPBearer(auto_error=False)


def current_user(
    st: StateDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> User:
    """The user behind the bearer token; 401 without a valid one."""
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise HTTPException(401, "missing bearer token", {"WWW-Authenticate": "Bearer"})
    user = user_store.authenticate(st.db, credentials.credentials)
    if user is None:
        raise HTTPException(401, "invalid or revoked token", {"WWW-Authenticate": "Bearer"})
    return user


UserDep = Annotated[User, Depends(current_user)]
# Ids in paths, queries and bodies are bounded, so a huge number is a 422, not a database
# overflow.
MAX_ID = schemas.MAX_ID
Id = Annotated[int, Path(ge=1, le=MAX_ID, description="a database id")]
Version = Annotated[int, Path(ge=1, le=MAX_ID, description="a profile version: 1, 2, ...")]
PatientFilter = Annotated[int | None, Query(ge=1, le=MAX_ID, description="only this patient's")]
AfterId = Annotated[
    int | None, Query(ge=1, le=MAX_ID, description="only those with a larger id (the next page)")
]
Limit = Annotated[int | None, Query(ge=1, le=validate.MAX_LIST, description="at most this many")]


def found(row: Any, what: str, ident: int) -> Any:
    """``row``, or a 404 naming what was not found (another user's rows are not found)."""
    if row is None:
        raise HTTPException(404, f"{what} {ident} not found")
    return row


def require_patient(st: State, user: User, patient_id: int) -> Any:
    """The patient, if ``user`` may see it; else a 404 (blocking: run it in a thread)."""
    return found(patient_store.get_patient(st.db, user, patient_id), "patient", patient_id)


def require_job(st: State, user: User, job_id: int) -> Any:
    """The job, if ``user`` may see it; else a 404 (blocking: run it in a thread)."""
    return found(job_store.get_job(st.db, user, job_id), "job", job_id)


@contextmanager
def walk_refused(too_long: str) -> Iterator[None]:
    """A walk on the job runner that took too long (``TimeoutError``: 503 saying
    ``too_long``) or lost a worker process (503): what the client can do about it."""
    try:
        yield
    except TimeoutError:
        raise HTTPException(503, too_long) from None
    except BrokenProcessPool:
        raise HTTPException(503, f"{WORKER_DIED}; try again") from None


async def walk_on_runner(st: State, spec: EpisodeSpec) -> EpisodeResult:
    """One episode on the job runner's worker processes, beside any learning job (an episode
    is seconds of CPU that would otherwise hold the API's GIL), within ``EPISODE_TIMEOUT_S``."""
    with walk_refused("the episode took too long; try fewer steps"):
        [result] = await asyncio.wait_for(
            run_in_threadpool(st.jobs.walk, [spec]), timeout=EPISODE_TIMEOUT_S
        )
    return result


def still_serving(st: StateDep) -> None:
    """503 once another server took the database (this one's lease is lost)."""
    # Answering on, this one would queue jobs that it can never run (they ended
    # "interrupted" at once) beside the one that serves it.
    if st.lease_lost is not None:
        raise HTTPException(503, f"{st.lease_lost}; this server answers no more requests "
                            "until it is restarted")  # fmt: skip


async def known_input_only(request: Request, _: UserDep) -> None:
    """A query parameter (or a body) the route does not take is a 422, never ignored: a
    script's ``?patient=3`` for ``?patient_id=3`` would otherwise be answered for every
    patient.
    After the token (every route here takes one): without it, a 401 and nothing more."""
    route = request.scope.get("route")
    if route is None:
        return
    taken: set[str] = set()
    todo = [route.dependant]
    while todo:  # the route's own parameters and those of its dependencies
        dependant = todo.pop()
        taken.update(p.alias for p in dependant.query_params)
        todo.extend(dependant.dependencies)
    # A body the route does not take is a 422 too ("unknown fields are rejected"); an
    # empty one, or an empty JSON object (some clients always send one), says nothing.
    sent = request.headers.get("content-length", "0") != "0" or (
        "transfer-encoding" in request.headers
    )
    if (
        sent
        and not route.dependant.body_params
        and (await request.body()).strip() not in (b"", b"{}")  # (capped: BodyLimit)
    ):
        raise RequestValidationError([{
            "loc": ("body",),
            "msg": f"{request.method} {route.path} takes no body",
            "type": "extra_forbidden",
        }])  # fmt: skip
    unknown = sorted(set(request.query_params) - taken)
    if unknown:
        takes = ", ".join(sorted(taken)) or "none"
        raise RequestValidationError([
            {
                "loc": ("query", name),
                "msg": f"unknown query parameter {name!r}; this route takes: {takes}",
                "type": "extra_forbidden",
            }
            for name in unknown
        ])  # fmt: skip


def api_router() -> APIRouter:
    """A noun's router: its routes under ``/api/v1``, each behind ``still_serving`` and
    ``known_input_only`` (and so the token), documenting the errors of ``API_ERRORS``."""
    # The prefix is the router's own, not added where it is included: a route's path
    # (``known_input_only``'s message) is then the full one.
    return APIRouter(
        prefix=PREFIX,
        responses=API_ERRORS,
        dependencies=[Depends(still_serving), Depends(known_input_only)],
    )
