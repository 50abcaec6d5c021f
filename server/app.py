"""The app factory: the REST API (``exogait.server.api``) and the live view (``/live/``,
``exogait.web.proxy``) in one FastAPI app, which opens the database when it starts."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from exogait.server.api.deps import State
from exogait.server.api.errors import add_error_handlers
from exogait.server.api.middleware import BodyLimit, Unexpected
from exogait.server.api.routes import ROUTERS
from exogait.sessions.lease import ServerLease
from exogait.sessions.stamp import VERSION
from exogait.web.proxy import close_upstream, live_router

log = logging.getLogger("exogait.api")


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
    add_error_handlers(app)
    app.include_router(live_router())
    for router in ROUTERS:
        app.include_router(router)
    return app
