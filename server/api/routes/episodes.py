"""``/api/v1/episodes``: one episode walked by physics on the job runner's workers and
stored, and the stored episodes read back."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Query
from fastapi.exceptions import RequestValidationError
from starlette.concurrency import run_in_threadpool

from exogait.models.patient import Patient as Body
from exogait.server.api import schemas
from exogait.server.api.deps import (
    MAX_ID,
    Id,
    PatientFilter,
    StateDep,
    UserDep,
    api_router,
    found,
    require_patient,
    walk_on_runner,
)
from exogait.sessions import episodes as episode_store
from exogait.sessions import validate
from exogait.sessions.requests import episode_spec

router = api_router()


@router.post("/episodes")
async def post_episode(body: schemas.EpisodeRequest, st: StateDep, user: UserDep) -> dict[str, Any]:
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


@router.get("/episodes")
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


@router.get("/episodes/{episode_id}")
async def get_episode(episode_id: Id, st: StateDep, user: UserDep) -> schemas.EpisodeOut:
    row = await run_in_threadpool(episode_store.get_episode, st.db, user, episode_id)
    return schemas.EpisodeOut.model_validate(found(row, "episode", episode_id))
