"""``/api/v1/jobs``: PI^2 learning jobs queued on the job runner, listed, read, cancelled,
resumed from their last completed update, and their learned gait saved as a profile. (A
job's event stream is ``job_events``.)"""

from __future__ import annotations

from typing import Annotated, Any, TypeVar

from fastapi import HTTPException, Query, Response
from starlette.concurrency import run_in_threadpool

from exogait.server.api import schemas
from exogait.server.api.deps import (
    AfterId,
    Id,
    Limit,
    PatientFilter,
    State,
    StateDep,
    UserDep,
    api_router,
    require_job,
    require_patient,
)
from exogait.server.api.errors import QUEUE_FULL
from exogait.server.api.routes.profiles import profile_out
from exogait.sessions import Invalid
from exogait.sessions import jobs as job_store
from exogait.sessions import profiles as profile_store
from exogait.sessions.errors import RETRY_AFTER_S
from exogait.sessions.launch import launch, resume
from exogait.sessions.queue import QueueFull
from exogait.sessions.requests import learn_spec

router = api_router()

CANCEL_TAKEN = "The cancel was taken: the running job ends after its update in progress."
JobModel = TypeVar("JobModel", bound=schemas.JobOut)


def with_cancel_state(st: State, out: JobModel, job: Any) -> JobModel:
    """``out`` saying whether the runner is ending the job on a cancel (not stored)."""
    out.cancel_requested = job.status in ("queued", "running") and st.jobs.cancelling(job.id)
    return out


def job_out(st: State, job: Any) -> schemas.JobOut:
    """The answer for a stored job."""
    return with_cancel_state(st, schemas.JobOut.model_validate(job), job)


def job_listed(st: State, job: Any, history: bool) -> schemas.JobListed:
    """A job in a listing: without its history (null) unless ``history``."""
    if history:
        out = schemas.JobListed.model_validate(job)
    else:  # a listing that never loaded the history (``job_store.list_jobs``)
        fields = set(schemas.JobListed.model_fields) - {"history", "cancel_requested"}
        values = {f: getattr(job, f) for f in fields}
        out = schemas.JobListed.model_validate({**values, "history": None})
    return with_cancel_state(st, out, job)


def full_queue() -> HTTPException:
    """429 with ``Retry-After``: the job queue has no room."""
    return HTTPException(
        429, "the job queue is full; try again later", {"Retry-After": str(RETRY_AFTER_S)}
    )


@router.post("/jobs", status_code=202, responses=QUEUE_FULL)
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
    return job_out(st, job)


@router.get("/jobs")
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
    return [job_listed(st, j, history) for j in rows]


@router.get("/jobs/{job_id}")
async def get_job(job_id: Id, st: StateDep, user: UserDep) -> schemas.JobOut:
    return job_out(st, await run_in_threadpool(require_job, st, user, job_id))


@router.post(
    "/jobs/{job_id}/cancel",
    responses={202: {"model": schemas.JobOut, "description": CANCEL_TAKEN}},
)
async def cancel_job(job_id: Id, st: StateDep, user: UserDep, response: Response) -> schemas.JobOut:
    """Cancel a job: a waiting (or interrupted) one is ``cancelled`` at once (200); one
    the runner has (running, or starting) ends after its update in progress or before its
    first (202, ``cancel_requested``)."""
    job = await run_in_threadpool(require_job, st, user, job_id)
    if job.status in ("queued", "running"):
        outcome = await run_in_threadpool(st.jobs.cancel, job_id)
        if outcome is not None:
            if outcome == "requested":
                response.status_code = 202
            return job_out(st, await run_in_threadpool(require_job, st, user, job_id))
        # It ended meanwhile (an end written late, after an outage): answer by what it is.
        job = await run_in_threadpool(require_job, st, user, job_id)
    if job.status == "interrupted":
        job = await run_in_threadpool(job_store.set_status, st.db, job_id, "cancelled")
        return job_out(st, job)
    raise HTTPException(
        409, f"job {job_id} is {job.status}; only queued, running or interrupted jobs cancel"
    )


@router.post("/jobs/{job_id}/resume", status_code=202, responses=QUEUE_FULL)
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
    return job_out(st, job)


@router.post("/jobs/{job_id}/profile", status_code=201)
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
