"""``/api/v1/audit``: the audit log, for admins: who made, changed, deleted, restored or
activated which patient, profile or user account, and who exported which gait cycle."""

from __future__ import annotations

from typing import Annotated

from fastapi import Query
from starlette.concurrency import run_in_threadpool

from exogait.server.api import schemas
from exogait.server.api.deps import MAX_ID, AfterId, Limit, StateDep, UserDep, api_router
from exogait.sessions import audit

router = api_router()


@router.get("/audit", responses={403: {"model": schemas.ErrorOut, "description": "not an admin"}})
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
