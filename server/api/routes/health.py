"""``/health`` and ``/ready``: the two routes that need no token, for a load balancer or a
container's health check."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from exogait.server.api import schemas
from exogait.server.api.deps import StateDep, still_serving
from exogait.sessions.stamp import VERSION

router = APIRouter()


@router.get("/health")
async def health() -> dict[str, str]:
    """Liveness: the process answers (``/ready`` says whether it can serve)."""
    return {"status": "ok", "version": VERSION}


@router.get(
    "/ready",
    responses={503: {"model": schemas.ErrorOut, "description": "cannot serve, and why"}},
)
async def ready(st: StateDep) -> dict[str, str]:
    """Readiness, for a load balancer or a container's health check: the database
    answers and this server still serves it (503 with the reason if not)."""
    still_serving(st)
    await run_in_threadpool(st.db.ping)  # unreachable: the 503 of every route
    return {"status": "ready", "version": VERSION}
