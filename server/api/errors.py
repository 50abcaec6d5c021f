"""How the API answers an error: the exception handlers, and the error responses every
route documents in OpenAPI.

Storage errors map to 404 / 409 / 403 / 422, a database that cannot be reached to 503 with
``Retry-After``; a 422 always has the shape of pydantic's (a list of ``{field, message,
type}``). Anything unexpected is answered by the ``Unexpected`` middleware
(``exogait.server.api.middleware``).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from exogait.server.api import schemas
from exogait.sessions import Conflict, Forbidden, Invalid, NotFound
from exogait.sessions.errors import DATABASE_UNAVAILABLE, RETRY_AFTER_S, DatabaseGone
from exogait.sessions.queue import Stopped

log = logging.getLogger("exogait.api")

FIELD_FIRST = re.compile(r"^([a-z][a-z0-9_]*(?:\.[a-z0-9_]+)*) (?:must|is|has|needs)\b")
"""A storage-layer message that starts with the name of its field ("mass_kg must be ...")."""

# Every route under /api/v1 needs a token and may answer these errors (documented in OpenAPI).
API_ERRORS: dict[int | str, dict[str, Any]] = {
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
# Only the routes that queue a job find the queue full.
QUEUE_FULL: dict[int | str, dict[str, Any]] = {
    429: {"model": schemas.ErrorOut, "description": "the job queue is full (Retry-After)"}
}

Handler = Callable[[Request, Any], Awaitable[JSONResponse]]


def field_error(error: dict[str, Any]) -> dict[str, str]:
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


def answer_with(status: int) -> Handler:
    """A handler answering ``status`` with the error's own message."""

    async def handler(_: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=status)

    return handler


async def unavailable(_: Request, exc: Exception) -> JSONResponse:
    """503 with ``Retry-After``: the database cannot be reached, for now."""
    log.warning("the database is unavailable: %s", str(exc).splitlines()[0])
    return JSONResponse(
        {"detail": "the database is unavailable; try again later"},
        status_code=503,
        headers={"Retry-After": str(RETRY_AFTER_S)},
    )


def gone_reporter() -> Callable[[DatabaseGone], None]:
    """A function that logs each ``DatabaseGone`` message once, not once per request (the
    live view's pages report through it too, as ``app.state.report_gone``)."""
    said: set[str] = set()

    def report_gone(exc: DatabaseGone) -> None:
        if str(exc) not in said:
            said.add(str(exc))
            log.error("%s", exc)

    return report_gone


async def stopped(_: Request, exc: Stopped) -> JSONResponse:
    """503: the job runner takes no more jobs."""
    return JSONResponse(
        {"detail": "this server runs no more learning jobs: it is stopping, or another "
                   "server serves its database now"}, status_code=503)  # fmt: skip


async def invalid(_: Request, exc: Invalid) -> JSONResponse:
    """422 for the storage layer's refusal, naming its field when its message starts with it."""
    # The same shape as pydantic's 422s; the storage layer's messages start with the field.
    message = str(exc)
    named = FIELD_FIRST.match(message)
    error = {"field": named.group(1) if named else "", "message": message, "type": "invalid"}
    return JSONResponse({"detail": [error]}, status_code=422)


async def validation(_: Request, exc: RequestValidationError) -> JSONResponse:
    """422 with one ``field_error`` per error pydantic found."""
    errors = [field_error(e) for e in exc.errors()]
    return JSONResponse({"detail": errors}, status_code=422)


def add_error_handlers(app: FastAPI) -> None:
    """Install the handlers above on ``app``, and ``app.state.report_gone``."""
    for error, status in ((NotFound, 404), (Conflict, 409), (Forbidden, 403)):
        app.add_exception_handler(error, answer_with(status))
    for error in DATABASE_UNAVAILABLE:
        app.add_exception_handler(error, unavailable)
    report_gone = gone_reporter()
    app.state.report_gone = report_gone

    async def gone(_: Request, exc: DatabaseGone) -> JSONResponse:
        # Not "try again later": nothing comes back until an administrator acts.
        report_gone(exc)
        return JSONResponse({"detail": exc.public}, status_code=503)

    app.add_exception_handler(DatabaseGone, gone)
    app.add_exception_handler(Stopped, stopped)
    app.add_exception_handler(Invalid, invalid)
    app.add_exception_handler(RequestValidationError, validation)
