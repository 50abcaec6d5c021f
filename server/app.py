"""The REST API (FastAPI) under ``/api/v1``: patients, profiles, episodes, learning jobs.

Everything but ``/health`` and the live view needs ``Authorization: Bearer <token>``; the
live view (``/live/``, ``exogait.web.proxy``) signs in with the same token, kept in a cookie.
A clinician sees only their own patients, profiles, jobs and episodes (another's answer 404);
an admin sees all.
Simulation never runs on the event loop: episodes (a profile's gait cycle too) and learning
jobs run on the shared ``JobQueue``'s worker processes, episodes with a time limit. Storage
errors map to 404 / 409 / 422, a database that cannot be reached to 503 with ``Retry-After``;
anything unexpected is logged and answered 500 with a short message, never a stack trace.
"""

from __future__ import annotations

import asyncio
import json
import logging
import re
from collections.abc import AsyncIterator
from concurrent.futures.process import BrokenProcessPool
from contextlib import asynccontextmanager
from typing import TYPE_CHECKING, Annotated, Any, Literal, TypeVar

from fastapi import APIRouter, Depends, FastAPI, Header, HTTPException, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response, StreamingResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.learning import LearnSpec
from exogait.models.patient import Patient as Body
from exogait.server import schemas
from exogait.sessions import (
    Conflict,
    Database,
    Forbidden,
    Invalid,
    NotFound,
    audit,
    exports,
    open_database,
    validate,
)
from exogait.sessions import episodes as episode_store
from exogait.sessions import jobs as job_store
from exogait.sessions import patients as patient_store
from exogait.sessions import profiles as profile_store
from exogait.sessions import users as user_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE, RETRY_AFTER_S, DatabaseGone
from exogait.sessions.job_events import DatabaseJobStore, replayed_event, started_event
from exogait.sessions.launch import launch, resume
from exogait.sessions.lease import ServerLease
from exogait.sessions.queue import JobQueue, QueueFull, Stopped
from exogait.sessions.requests import cost_weights, episode_spec, learn_spec
from exogait.sessions.runner import WORKER_DIED
from exogait.sessions.stamp import VERSION
from exogait.sessions.tables import User
from exogait.web.proxy import close_upstream, live_router

if TYPE_CHECKING:
    from exogait.web.live import LiveView

log = logging.getLogger("exogait.api")

EPISODE_TIMEOUT_S = 60.0
KEEP_ALIVE_S = 15.0
"""An event stream sends a comment line after this long without an event."""
MAX_BODY_BYTES = 1 << 20
"""The largest request body (1 MiB; a profile or a job spec is under 2 kB): a larger one is
refused before it is read, rather than parsed and then found invalid."""
TOO_BIG = f"the request body is over {MAX_BODY_BYTES // 1024} kB"
FIELD_FIRST = re.compile(r"^([a-z][a-z0-9_]*(?:\.[a-z0-9_]+)*) (?:must|is|has|needs)\b")
"""A storage-layer message that starts with the name of its field ("mass_kg must be ...")."""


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
        self.jobs.forget_unrecorded()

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


bearer = HTTPBearer(auto_error=False)


async def walk_on_runner(st: State, spec: EpisodeSpec) -> EpisodeResult:
    """One episode on the job runner's worker processes, beside any learning job (an episode
    is seconds of CPU that would otherwise hold the API's GIL), within ``EPISODE_TIMEOUT_S``."""
    try:
        [result] = await asyncio.wait_for(
            run_in_threadpool(st.jobs.walk, [spec]), timeout=EPISODE_TIMEOUT_S
        )
    except TimeoutError:
        raise HTTPException(503, "the episode took too long; try fewer steps") from None
    except BrokenProcessPool:
        raise HTTPException(503, f"{WORKER_DIED}; try again") from None
    return result


def found(row: Any, what: str, ident: int) -> Any:
    """``row``, or a 404 naming what was not found (another user's rows are not found)."""
    if row is None:
        raise HTTPException(404, f"{what} {ident} not found")
    return row


def get_state(request: Request) -> State:
    return request.app.state.exogait


StateDep = Annotated[State, Depends(get_state)]
CANCEL_TAKEN = "The cancel was taken: the running job ends after its update in progress."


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
JobModel = TypeVar("JobModel", bound=schemas.JobOut)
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


def _field_error(error: dict[str, Any]) -> dict[str, str]:
    """One entry of a 422 from pydantic's error: the field's dotted path ("weights.w1",
    "query.limit"), and for a body that is not JSON at all, no field (pydantic's location is
    then the character it stopped at) and a message that says where and why."""
    if error["type"] == "json_invalid":
        at = error["loc"][-1]
        why = (error.get("ctx") or {}).get("error", "")
        message = f"the body is not valid JSON at character {at}" + (f": {why}" if why else "")
        return {"field": "", "message": message, "type": error["type"]}
    field = ".".join(str(p) for p in error["loc"] if p != "body")
    return {"field": field, "message": error["msg"], "type": error["type"]}


async def send_json(send: Any, status: int, detail: str) -> None:
    """An ASGI answer ``{"detail": detail}`` from a middleware, outside FastAPI's responses."""
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status, "headers": [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
    ]})  # fmt: skip
    await send({"type": "http.response.body", "body": body})


class HttpMiddleware:
    """An ASGI middleware that acts on HTTP requests only (``http``), passing the rest on."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
        else:
            await self.http(scope, receive, send)

    async def http(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        raise NotImplementedError


class Unexpected(HttpMiddleware):
    """An unexpected error is logged once, with its traceback, and answered with a 500 that
    shows nothing of it. (Starlette's handler for ``Exception`` answers, then raises the error
    again for the server, which logs the traceback a second time.)"""

    async def http(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        started = False

        async def send_started(message: dict[str, Any]) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, send_started)
        except Exception:
            if started:  # half an answer is out: the server can only cut it short
                raise
            log.exception("unexpected error")
            await send_json(send, 500, "internal error; it has been logged")


class BodyLimit(HttpMiddleware):
    """413 for a request body over ``MAX_BODY_BYTES``, before any of it is read when its
    Content-Length says so, else (a chunked body) as soon as that much has come to a route
    that reads it: FastAPI reads a body whole, before it checks the token (a route that takes
    no body reads one after the token, to refuse it)."""

    async def http(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        length = dict(scope["headers"]).get(b"content-length", b"0")
        if not length.isdigit() or int(length) > MAX_BODY_BYTES:
            await send_json(send, 413, TOO_BIG)
            return
        received = 0

        async def receive_at_most() -> dict[str, Any]:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > MAX_BODY_BYTES:
                    # FastAPI passes an HTTPException raised while it reads the body on to
                    # the app's handler, which answers it like any other error. (The one
                    # streamed answer, a job's events, takes no body: read and refused
                    # before it starts, ``known_input_only``.)
                    raise HTTPException(413, TOO_BIG)
            return message

        await self.app(scope, receive_at_most, send)


def create_app(
    db_url: str | None = None,
    workers: int | None = None,
    queue_size: int = 8,
    live_port: int | None = 0,
    lease: ServerLease | None = None,
) -> FastAPI:
    """The API app; the database is opened (and migrated) when the app starts.

    ``live_port`` is the loopback port of the live view's viser server (0: any free port;
    None: no live view); browsers reach it through ``/live/`` only. ``lease``: the database's
    server lease, if the caller took it already (else the app takes it when it starts).
    """

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.exogait = State(db_url, workers, queue_size, live_port, lease)
        if app.state.exogait.interrupted:
            log.warning("jobs interrupted by a restart: %s", app.state.exogait.interrupted)
        try:
            yield
        finally:
            await close_upstream(app)
            app.state.exogait.close()

    app = FastAPI(
        title="exogait",
        version=VERSION,
        description="Adaptive uphill gait for a crutch-assisted lower-limb exoskeleton.",
        lifespan=lifespan,
    )
    app.add_middleware(BodyLimit)
    app.add_middleware(Unexpected)  # added last: the outermost of the two

    def answer_with(status: int):
        async def handler(_: Request, exc: Exception) -> JSONResponse:
            return JSONResponse({"detail": str(exc)}, status_code=status)

        return handler

    for error, status in ((NotFound, 404), (Conflict, 409), (Forbidden, 403)):
        app.add_exception_handler(error, answer_with(status))

    async def unavailable(_: Request, exc: Exception) -> JSONResponse:
        log.warning("the database is unavailable: %s", str(exc).splitlines()[0])
        return JSONResponse(
            {"detail": "the database is unavailable; try again later"},
            status_code=503,
            headers={"Retry-After": str(RETRY_AFTER_S)},
        )

    for error in DATABASE_UNAVAILABLE:
        app.add_exception_handler(error, unavailable)

    said: set[str] = set()

    def report_gone(exc: DatabaseGone) -> None:
        """Log each such message once, not once per request (the live view's pages too)."""
        if str(exc) not in said:
            said.add(str(exc))
            log.error("%s", exc)

    app.state.report_gone = report_gone

    @app.exception_handler(DatabaseGone)
    async def gone(_: Request, exc: DatabaseGone) -> JSONResponse:
        # Not "try again later": nothing comes back until an administrator acts.
        report_gone(exc)
        return JSONResponse({"detail": exc.public}, status_code=503)

    @app.exception_handler(Stopped)
    async def stopped(_: Request, exc: Stopped) -> JSONResponse:
        return JSONResponse(
            {"detail": "this server runs no more learning jobs: it is stopping, or another "
                       "server serves its database now"}, status_code=503)  # fmt: skip

    @app.exception_handler(Invalid)
    async def invalid(_: Request, exc: Invalid) -> JSONResponse:
        # The same shape as pydantic's 422s; the storage layer's messages start with the field.
        message = str(exc)
        named = FIELD_FIRST.match(message)
        error = {"field": named.group(1) if named else "", "message": message, "type": "invalid"}
        return JSONResponse({"detail": [error]}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [_field_error(e) for e in exc.errors()]
        return JSONResponse({"detail": errors}, status_code=422)

    app.include_router(live_router())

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

    def still_serving(st: StateDep) -> None:
        # Another server took the database: answering on, this one would queue jobs that it
        # can never run (they ended "interrupted" at once) beside the one that serves it.
        if st.lease_lost is not None:
            raise HTTPException(503, f"{st.lease_lost}; this server answers no more requests "
                                "until it is restarted")  # fmt: skip

    @app.get("/health")
    async def health() -> dict[str, str]:
        """Liveness: the process answers (``/ready`` says whether it can serve)."""
        return {"status": "ok", "version": VERSION}

    @app.get(
        "/ready",
        responses={503: {"model": schemas.ErrorOut, "description": "cannot serve, and why"}},
    )
    async def ready(st: StateDep) -> dict[str, str]:
        """Readiness, for a load balancer or a container's health check: the database
        answers and this server still serves it (503 with the reason if not)."""
        still_serving(st)
        await run_in_threadpool(st.db.ping)  # unreachable: the 503 of every route
        return {"status": "ready", "version": VERSION}

    # Every route below needs a token and may answer these errors (documented in OpenAPI).
    errors: dict[int | str, dict[str, Any]] = {
        401: {"model": schemas.ErrorOut, "description": "no valid bearer token"},
        404: {"model": schemas.ErrorOut, "description": "not found, or not yours"},
        409: {"model": schemas.ErrorOut, "description": "contradicts what is stored"},
        422: {"model": schemas.ValidationErrorOut, "description": "invalid input"},
        413: {"model": schemas.ErrorOut, "description": "the request body is over 1 MiB"},
        500: {"model": schemas.ErrorOut, "description": "an unexpected error (logged)"},
        503: {
            "model": schemas.ErrorOut,
            "description": "the database cannot be reached (Retry-After), or an episode took "
            "too long or lost its worker",
        },
    }

    api = APIRouter(
        prefix="/api/v1",
        responses=errors,
        dependencies=[Depends(still_serving), Depends(known_input_only)],
    )
    # Only the routes that queue a job find the queue full.
    queued: dict[int | str, dict[str, Any]] = {
        429: {"model": schemas.ErrorOut, "description": "the job queue is full (Retry-After)"}
    }

    # -- patients ----------------------------------------------------------------------------

    def patient_out(p: Any) -> schemas.PatientOut:
        return schemas.PatientOut.model_validate(p)

    def require_patient(st: State, user: User, patient_id: int) -> Any:
        return found(patient_store.get_patient(st.db, user, patient_id), "patient", patient_id)

    @api.post("/patients", status_code=201)
    async def create_patient(
        body: schemas.PatientCreate, st: StateDep, user: UserDep
    ) -> schemas.PatientOut:
        p = await run_in_threadpool(patient_store.create_patient, st.db, user, **body.model_dump())
        return patient_out(p)

    @api.get("/patients")
    async def list_patients(
        st: StateDep,
        user: UserDep,
        include_deleted: Annotated[
            bool, Query(description="true: deleted patients too (their deleted_at is set)")
        ] = False,
        after_id: AfterId = None,
        limit: Limit = None,
    ) -> list[schemas.PatientOut]:
        """Your patients (an admin: everyone's), oldest first. Page through them with
        ``limit`` and ``after_id`` (the last id of the previous page)."""
        rows = await run_in_threadpool(
            lambda: patient_store.list_patients(
                st.db, user, include_deleted=include_deleted, after_id=after_id, limit=limit
            )
        )
        return [patient_out(p) for p in rows]

    @api.get("/patients/{patient_id}")
    async def get_patient(patient_id: Id, st: StateDep, user: UserDep) -> schemas.PatientOut:
        return patient_out(await run_in_threadpool(require_patient, st, user, patient_id))

    @api.patch("/patients/{patient_id}")
    async def update_patient(
        patient_id: Id, body: schemas.PatientUpdate, st: StateDep, user: UserDep
    ) -> schemas.PatientOut:
        """Change some of the patient's fields; an admin may also hand the patient to
        another clinician (``owner_id``). Every change is in the audit log."""
        changes = body.model_dump(exclude_unset=True)
        await run_in_threadpool(require_patient, st, user, patient_id)
        p = await run_in_threadpool(
            lambda: patient_store.update_patient(st.db, user, patient_id, **changes)
        )
        return patient_out(p)

    @api.delete("/patients/{patient_id}", status_code=204)
    async def delete_patient(patient_id: Id, st: StateDep, user: UserDep) -> Response:
        """Delete a patient (undone by ``/restore``): its profiles go with it, and its
        queued and running learning jobs are cancelled."""
        await run_in_threadpool(require_patient, st, user, patient_id)
        deleted = await run_in_threadpool(patient_store.delete_patient, st.db, user, patient_id)
        why = f"its patient {deleted.code} was deleted"
        # Its learning jobs stop (after the update in progress): their gait could not be
        # saved for a deleted patient, and they would hold the runner for nothing.
        for status in ("queued", "running"):
            jobs = await run_in_threadpool(
                lambda s=status: job_store.list_jobs(
                    st.db, user, status=s, patient_id=patient_id, history=False
                )
            )
            for job in jobs:
                await run_in_threadpool(st.jobs.cancel, job.id, why)
        return Response(status_code=204)

    @api.post("/patients/{patient_id}/restore")
    async def restore_patient(patient_id: Id, st: StateDep, user: UserDep) -> schemas.PatientOut:
        """Undo a delete: the patient and its profiles are back (409 if it is not deleted)."""
        return patient_out(
            await run_in_threadpool(patient_store.restore_patient, st.db, user, patient_id)
        )

    # -- profiles ----------------------------------------------------------------------------

    def profile_out(p: Any) -> schemas.ProfileOut:
        return schemas.ProfileOut(
            id=p.id,
            patient_id=p.patient_id,
            version=p.version,
            k=p.k,
            t=p.t,
            slope_deg=p.slope_deg,
            weights={"w1": p.w1, "w2": p.w2, "w3": p.w3},
            gait=p.gait,
            job_id=p.job_id,
            created_by=p.created_by,
            stamp=p.stamp,
            created_at=p.created_at,
            is_active=p.is_active,
        )

    @api.post("/patients/{patient_id}/profiles", status_code=201)
    async def create_profile(
        patient_id: Id, body: schemas.ProfileCreate, st: StateDep, user: UserDep
    ) -> schemas.ProfileOut:
        await run_in_threadpool(require_patient, st, user, patient_id)
        p = await run_in_threadpool(
            lambda: profile_store.create_version(
                st.db,
                user,
                patient_id,
                k=body.k,
                t=body.t,
                slope_deg=body.slope_deg,
                weights=cost_weights(body.weights),
                gait=body.gait.model_dump(),
                activate=body.activate,
            )
        )
        return profile_out(p)

    @api.get("/patients/{patient_id}/profiles")
    async def list_profiles(
        patient_id: Id, st: StateDep, user: UserDep
    ) -> list[schemas.ProfileOut]:
        await run_in_threadpool(require_patient, st, user, patient_id)
        rows = await run_in_threadpool(profile_store.list_versions, st.db, user, patient_id)
        return [profile_out(p) for p in rows]

    @api.get("/patients/{patient_id}/profiles/{version}")
    async def get_profile_version(
        patient_id: Id, version: Version, st: StateDep, user: UserDep
    ) -> schemas.ProfileOut:
        await run_in_threadpool(require_patient, st, user, patient_id)
        p = await run_in_threadpool(profile_store.get_version, st.db, user, patient_id, version)
        return profile_out(found(p, "profile version", version))

    @api.post("/patients/{patient_id}/profiles/{version}/activate")
    async def activate_profile(
        patient_id: Id, version: Version, st: StateDep, user: UserDep
    ) -> schemas.ProfileOut:
        await run_in_threadpool(require_patient, st, user, patient_id)
        p = await run_in_threadpool(profile_store.activate, st.db, user, patient_id, version)
        return profile_out(p)

    @api.get(
        "/profiles/{profile_id}/trajectory",
        response_class=Response,
        responses={
            200: {
                "content": {"application/json": {}, "text/csv": {}},
                "description": "joint angles of one gait cycle (rad), as JSON or CSV",
            },
            409: {
                "model": schemas.ErrorOut,
                "description": "the profile's gait falls within its gait cycle: not exported",
            },
        },
    )
    async def profile_trajectory(
        profile_id: Id,
        st: StateDep,
        user: UserDep,
        format: Annotated[
            Literal["csv", "json"], Query(description="json (with the stamp) or csv")
        ] = "json",
    ) -> Response:
        """The hip and knee angles of the profile's gait cycle at 100 Hz, walked now by
        physics for the profile's patient as recorded now (the JSON names the body); logged
        in the audit log. 409 if the gait falls within the cycle."""
        profile = await run_in_threadpool(profile_store.get_profile, st.db, user, profile_id)
        found(profile, "profile", profile_id)
        patient = await run_in_threadpool(require_patient, st, user, profile.patient_id)
        body = patient.body()
        spec = exports.profile_cycle_spec(profile, body)
        try:
            cycle = exports.exportable_cycle(await walk_on_runner(st, spec), profile)
        except exports.UnstableCycle as exc:
            raise HTTPException(409, str(exc)) from None
        walked_for = exports.walked_for(body)
        await run_in_threadpool(
            profile_store.record_export, st.db, user, profile_id, format, walked_for
        )
        if format == "json":
            return JSONResponse(exports.cycle_json(cycle, profile_id, body))
        return Response(exports.cycle_csv(cycle), media_type="text/csv")

    # -- episodes ----------------------------------------------------------------------------

    @api.post("/episodes")
    async def post_episode(
        body: schemas.EpisodeRequest, st: StateDep, user: UserDep
    ) -> dict[str, Any]:
        """Walk one episode by physics (at most 12 steps, within 60 s, else 503) and store
        it: its per-step metrics, cost and stamp. ``patient_id`` walks one of your patients'
        bodies (default: 75 kg, 1.75 m); ``fixed_step_m`` walks the fixed-step baseline."""
        if body.fixed_step_m is not None:
            given = [name for name in ("k", "t") if name in body.model_fields_set]
            if given:  # as the CLI: an option that would be ignored is an error
                raise RequestValidationError([{
                    "loc": ("body", given[0]),
                    "msg": f"{given[0]}: a fixed-step episode has no k or t; give one or the other",
                    "type": "value_error",
                }])  # fmt: skip
        patient = Body()
        if body.patient_id is not None:
            patient = (await run_in_threadpool(require_patient, st, user, body.patient_id)).body()
        spec = episode_spec(body, patient)
        result = await walk_on_runner(st, spec)
        metrics = result.metrics()
        row = await run_in_threadpool(
            episode_store.create_episode, st.db, user, spec, metrics, patient_id=body.patient_id
        )
        return {"id": row.id, "stamp": row.stamp, **metrics}

    @api.get("/audit", responses={403: {"model": schemas.ErrorOut, "description": "not an admin"}})
    async def read_audit_log(
        st: StateDep,
        user: UserDep,
        entity: Annotated[schemas.AuditEntity | None, Query()] = None,
        entity_id: Annotated[int | None, Query(ge=1, le=MAX_ID, description="needs entity")] = None,
        actor_id: Annotated[int | None, Query(ge=1, le=MAX_ID, description="by this user")] = None,
        after_id: AfterId = None,
        limit: Limit = None,
    ) -> list[schemas.AuditOut]:
        """The audit log, oldest first (admins only): patients and profiles made, changed,
        deleted, restored, activated, and gait cycles exported."""
        rows = await run_in_threadpool(
            lambda: audit.read_log(
                st.db,
                user,
                entity=entity,
                entity_id=entity_id,
                actor_id=actor_id,
                after_id=after_id,
                limit=limit,
            )
        )
        return [schemas.AuditOut.model_validate(r) for r in rows]

    @api.get("/episodes")
    async def list_episodes(
        st: StateDep,
        user: UserDep,
        patient_id: PatientFilter = None,
        before_id: Annotated[
            int | None,
            Query(ge=1, le=MAX_ID, description="only those with a smaller id (the next page)"),
        ] = None,
        limit: Annotated[int, Query(ge=1, le=validate.MAX_LIST)] = 100,
    ) -> list[schemas.EpisodeOut]:
        """The stored episodes you may see (yours, those run on your patients; an admin:
        all), newest first. Page back through them with ``limit`` and ``before_id`` (the
        last id of the previous page)."""
        rows = await run_in_threadpool(
            lambda: episode_store.list_episodes(
                st.db, user, patient_id=patient_id, before_id=before_id, limit=limit
            )
        )
        return [schemas.EpisodeOut.model_validate(e) for e in rows]

    @api.get("/episodes/{episode_id}")
    async def get_episode(episode_id: Id, st: StateDep, user: UserDep) -> schemas.EpisodeOut:
        row = await run_in_threadpool(episode_store.get_episode, st.db, user, episode_id)
        return schemas.EpisodeOut.model_validate(found(row, "episode", episode_id))

    # -- jobs --------------------------------------------------------------------------------

    def with_cancel_state(out: JobModel, job: Any) -> JobModel:
        out.cancel_requested = job.status in ("queued", "running") and (
            app.state.exogait.jobs.cancelling(job.id)
        )
        return out

    def job_out(job: Any) -> schemas.JobOut:
        return with_cancel_state(schemas.JobOut.model_validate(job), job)

    def job_listed(job: Any, history: bool) -> schemas.JobListed:
        if history:
            out = schemas.JobListed.model_validate(job)
        else:  # a listing that never loaded the history (``job_store.list_jobs``)
            fields = set(schemas.JobListed.model_fields) - {"history", "cancel_requested"}
            values = {f: getattr(job, f) for f in fields}
            out = schemas.JobListed.model_validate({**values, "history": None})
        return with_cancel_state(out, job)

    def require_job(st: State, user: User, job_id: int) -> Any:
        return found(job_store.get_job(st.db, user, job_id), "job", job_id)

    def full_queue() -> HTTPException:
        return HTTPException(
            429, "the job queue is full; try again later", {"Retry-After": str(RETRY_AFTER_S)}
        )

    @api.post("/jobs", status_code=202, responses=queued)
    async def create_job(body: schemas.JobCreate, st: StateDep, user: UserDep) -> schemas.JobOut:
        """Queue a PI^2 learning job for one of your patients (``queued``); follow it at
        ``/jobs/{id}/events``, save its learned gait with ``/jobs/{id}/profile``."""
        patient = await run_in_threadpool(require_patient, st, user, body.patient_id)
        try:
            spec = learn_spec(body, patient.body())
        except ValueError as exc:
            raise Invalid(str(exc)) from None
        try:
            job = await run_in_threadpool(launch, st.db, st.jobs, user, spec, body.patient_id)
        except QueueFull:
            raise full_queue() from None
        return job_out(job)

    @api.get("/jobs")
    async def list_jobs(
        st: StateDep,
        user: UserDep,
        status: Annotated[schemas.JobStatus | None, Query()] = None,
        patient_id: PatientFilter = None,
        after_id: AfterId = None,
        limit: Limit = None,
        history: Annotated[
            bool, Query(description="false: leave each job's history out (it is null)")
        ] = True,
    ) -> list[schemas.JobListed]:
        """The jobs you may see (yours, those run on your patients; an admin: all), oldest
        first; ``status`` and ``patient_id`` keep only those jobs. Page through them with
        ``limit`` and ``after_id`` (the last id of the previous page)."""
        rows = await run_in_threadpool(
            lambda: job_store.list_jobs(
                st.db,
                user,
                status=status,
                patient_id=patient_id,
                after_id=after_id,
                limit=limit,
                history=history,
            )
        )
        return [job_listed(j, history) for j in rows]

    @api.get("/jobs/{job_id}")
    async def get_job(job_id: Id, st: StateDep, user: UserDep) -> schemas.JobOut:
        return job_out(await run_in_threadpool(require_job, st, user, job_id))

    @api.post(
        "/jobs/{job_id}/cancel",
        responses={202: {"model": schemas.JobOut, "description": CANCEL_TAKEN}},
    )
    async def cancel_job(
        job_id: Id, st: StateDep, user: UserDep, response: Response
    ) -> schemas.JobOut:
        """Cancel a job: a waiting (or interrupted) one is ``cancelled`` at once (200); one
        the runner has (running, or starting) ends after its update in progress or before its
        first (202, ``cancel_requested``)."""
        job = await run_in_threadpool(require_job, st, user, job_id)
        if job.status in ("queued", "running"):
            outcome = await run_in_threadpool(st.jobs.cancel, job_id)
            if outcome is not None:
                if outcome == "requested":
                    response.status_code = 202
                return job_out(await run_in_threadpool(require_job, st, user, job_id))
            # It ended meanwhile (an end written late, after an outage): answer by what it is.
            job = await run_in_threadpool(require_job, st, user, job_id)
        if job.status == "interrupted":
            job = await run_in_threadpool(job_store.set_status, st.db, job_id, "cancelled")
            return job_out(job)
        raise HTTPException(
            409, f"job {job_id} is {job.status}; only queued, running or interrupted jobs cancel"
        )

    @api.post("/jobs/{job_id}/resume", status_code=202, responses=queued)
    async def resume_job(job_id: Id, st: StateDep, user: UserDep) -> schemas.JobOut:
        """Queue an interrupted, cancelled or failed job again, from the checkpoint of its
        last completed update: it ends as an uninterrupted run with its seed would. 409 if it
        is queued, running or succeeded, or if its updates were made by another version of
        the science (its stamp)."""
        job = await run_in_threadpool(require_job, st, user, job_id)
        try:
            job = await run_in_threadpool(resume, st.db, st.jobs, job)
        except QueueFull:
            raise full_queue() from None
        return job_out(job)

    @api.get(
        "/jobs/{job_id}/events",
        response_class=StreamingResponse,
        responses={200: {"content": {"text/event-stream": {}}, "description": "event stream"}},
    )
    async def job_events(
        job_id: Id,
        st: StateDep,
        user: UserDep,
        last_event_id: Annotated[int | None, Header(ge=-1)] = None,
    ) -> StreamingResponse:
        """Server-Sent Events: ``started`` when the job starts running, the updates so far
        and each new one, then an ``end`` event. A resumed job's stream gives the updates of
        its earlier runs first, then ``started`` when it runs again.

        Each update's SSE id is its index: a client that reconnects with ``Last-Event-ID``
        (browsers' EventSource do) gets only the updates after that one."""
        job = await run_in_threadpool(require_job, st, user, job_id)
        events = st.jobs.subscribe_async(job_id)
        if events is None:  # it may have finished since it was read: replay what is stored
            job = await run_in_threadpool(require_job, st, user, job_id)
        seen = -1 if last_event_id is None else last_event_id

        def sse(kind: str, data: dict[str, Any]) -> str:
            ident = f"id: {data['index']}\n" if kind == "update" else ""
            return f"{ident}event: {kind}\ndata: {json.dumps(data)}\n\n"

        async def stream() -> AsyncIterator[str]:
            if events is None:  # finished before we asked: replay the stored history
                spec = LearnSpec.from_dict(job.spec)
                if job.started_at is not None and seen < 0:
                    yield sse("started", started_event(spec))
                for i, record in enumerate(job.history):
                    if i <= seen:
                        continue
                    last = i == len(job.history) - 1
                    event = replayed_event(record, spec, last and job.status == "succeeded")
                    yield sse("update", event)
                end = {"type": "end", "status": job.status, "result": job.result}
                if job.error is not None:  # as the live stream's end says it
                    end["error"] = job.error
                yield sse("end", end)
                return
            while True:
                # Waits on the event loop, not in a worker thread: a thread per open stream
                # would soon take every thread the API's requests need.
                try:
                    event = await asyncio.wait_for(events.get(), KEEP_ALIVE_S)
                except TimeoutError:
                    yield ": keep-alive\n\n"
                    continue
                if event is None:
                    return
                if event["type"] == "update" and event["index"] <= seen:
                    continue
                if event["type"] == "started" and seen >= 0:  # seen before the reconnect
                    continue
                yield sse(event["type"], event)

        return StreamingResponse(stream(), media_type="text/event-stream")

    @api.post("/jobs/{job_id}/profile", status_code=201)
    async def save_job_as_profile(
        job_id: Id, st: StateDep, user: UserDep, body: schemas.JobSaveProfile | None = None
    ) -> schemas.ProfileOut:
        """Store the job's learned [k, t] as the patient's next profile version (active
        unless ``activate`` is false): a succeeded job's result, or the best evaluated gait of
        one cancelled or interrupted after some updates. 409 if the job has no evaluated
        gait, if that gait fell, or if that gait of the job was saved already (a job resumed
        since, with a better gait now, saves it as the next version)."""
        activate = (body or schemas.JobSaveProfile()).activate
        p = await run_in_threadpool(
            lambda: profile_store.save_job(st.db, user, job_id, activate=activate)
        )
        return profile_out(p)

    app.include_router(api)
    return app
