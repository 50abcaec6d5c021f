"""``/api/v1/patients/{id}/profiles`` and ``/api/v1/profiles/{id}/trajectory``: a patient's
gait profiles, versioned (one active), and a profile's gait cycle exported as JSON or CSV."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import HTTPException, Query
from fastapi.responses import JSONResponse, Response
from starlette.concurrency import run_in_threadpool

from exogait.server.api import schemas
from exogait.server.api.deps import (
    Id,
    StateDep,
    UserDep,
    Version,
    api_router,
    found,
    require_patient,
    walk_on_runner,
)
from exogait.sessions import exports
from exogait.sessions import profiles as profile_store
from exogait.sessions.requests import cost_weights

router = api_router()


def profile_out(p: Any) -> schemas.ProfileOut:
    """The answer for a stored profile version (its weights as one object)."""
    return schemas.ProfileOut(
        id=p.id,
        patient_id=p.patient_id,
        version=p.version,
        k=p.k,
        t=p.t,
        slope_deg=p.slope_deg,
        weights={"w1": p.w1, "w2": p.w2, "w3": p.w3, "w4": p.w4},
        gait=p.gait,
        job_id=p.job_id,
        created_by=p.created_by,
        stamp=p.stamp,
        created_at=p.created_at,
        is_active=p.is_active,
    )


@router.post("/patients/{patient_id}/profiles", status_code=201)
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
            weights=cost_weights(body.weights, body.gait.cost_form),
            gait=body.gait.model_dump(),
            activate=body.activate,
        )
    )
    return profile_out(p)


@router.get("/patients/{patient_id}/profiles")
async def list_profiles(patient_id: Id, st: StateDep, user: UserDep) -> list[schemas.ProfileOut]:
    await run_in_threadpool(require_patient, st, user, patient_id)
    rows = await run_in_threadpool(profile_store.list_versions, st.db, user, patient_id)
    return [profile_out(p) for p in rows]


@router.get("/patients/{patient_id}/profiles/{version}")
async def get_profile_version(
    patient_id: Id, version: Version, st: StateDep, user: UserDep
) -> schemas.ProfileOut:
    await run_in_threadpool(require_patient, st, user, patient_id)
    p = await run_in_threadpool(profile_store.get_version, st.db, user, patient_id, version)
    return profile_out(found(p, "profile version", version))


@router.post("/patients/{patient_id}/profiles/{version}/activate")
async def activate_profile(
    patient_id: Id, version: Version, st: StateDep, user: UserDep
) -> schemas.ProfileOut:
    await run_in_threadpool(require_patient, st, user, patient_id)
    p = await run_in_threadpool(profile_store.activate, st.db, user, patient_id, version)
    return profile_out(p)


@router.get(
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
