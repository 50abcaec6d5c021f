"""``/api/v1/patients``: a clinician's patients, made, read, changed, deleted (softly) and
restored; an admin's are everyone's."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Query, Response
from starlette.concurrency import run_in_threadpool

from exogait.server.api import schemas
from exogait.server.api.deps import (
    AfterId,
    Id,
    Limit,
    StateDep,
    UserDep,
    api_router,
    require_patient,
)
from exogait.sessions import jobs as job_store
from exogait.sessions import patients as patient_store

router = api_router()


def patient_out(p: Any) -> schemas.PatientOut:
    """The answer for a stored patient."""
    return schemas.PatientOut.model_validate(p)


@router.post("/patients", status_code=201)
async def create_patient(
    body: schemas.PatientCreate, st: StateDep, user: UserDep
) -> schemas.PatientOut:
    p = await run_in_threadpool(patient_store.create_patient, st.db, user, **body.model_dump())
    return patient_out(p)


@router.get("/patients")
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


@router.get("/patients/{patient_id}")
async def get_patient(patient_id: Id, st: StateDep, user: UserDep) -> schemas.PatientOut:
    return patient_out(await run_in_threadpool(require_patient, st, user, patient_id))


@router.patch("/patients/{patient_id}")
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


@router.delete("/patients/{patient_id}", status_code=204)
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


@router.post("/patients/{patient_id}/restore")
async def restore_patient(patient_id: Id, st: StateDep, user: UserDep) -> schemas.PatientOut:
    """Undo a delete: the patient and its profiles are back (409 if it is not deleted)."""
    return patient_out(
        await run_in_threadpool(patient_store.restore_patient, st.db, user, patient_id)
    )
