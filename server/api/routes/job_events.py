"""``/api/v1/jobs/{id}/events``: a learning job's Server-Sent Events, live from the job
runner while the job is in it, else replayed from the database."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import Header
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from exogait.models.learning import LearnSpec
from exogait.server.api.deps import Id, StateDep, UserDep, api_router, require_job
from exogait.sessions.job_events import replayed_event, started_event

router = api_router()

KEEP_ALIVE_S = 15.0
"""An event stream sends a comment line after this long without an event."""


def sse(kind: str, data: dict[str, Any]) -> str:
    """One event of the stream; an update's SSE id is its index."""
    ident = f"id: {data['index']}\n" if kind == "update" else ""
    return f"{ident}event: {kind}\ndata: {json.dumps(data)}\n\n"


async def replayed(job: Any, seen: int) -> AsyncIterator[str]:
    """The stream of a job the runner no longer holds, from what is stored: ``started``,
    its updates after the ``seen`` one, and its end."""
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


async def live(events: asyncio.Queue[dict[str, Any] | None], seen: int) -> AsyncIterator[str]:
    """The stream of a job in the runner: its events after the ``seen`` update, until its
    end (``None``), with a keep-alive comment when none comes for ``KEEP_ALIVE_S``."""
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


@router.get(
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
    seen = -1 if last_event_id is None else last_event_id
    if events is None:  # finished since it was read, or before: replay what is stored now
        job = await run_in_threadpool(require_job, st, user, job_id)
        return StreamingResponse(replayed(job, seen), media_type="text/event-stream")
    return StreamingResponse(live(events, seen), media_type="text/event-stream")
