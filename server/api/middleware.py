"""The app's two ASGI middlewares: ``Unexpected`` (an unexpected error is a 500 logged
once) and ``BodyLimit`` (a body over 1 MiB is a 413, refused before it is read)."""

from __future__ import annotations

import json
import logging
from typing import Any

from fastapi import HTTPException

log = logging.getLogger("exogait.api")

MAX_BODY_BYTES = 1 << 20
"""The largest request body (1 MiB; a profile or a job spec is under 2 kB): a larger one is
refused before it is read, rather than parsed and then found invalid."""
TOO_BIG = f"the request body is over {MAX_BODY_BYTES // 1024} kB"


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
                    # before it starts, ``deps.known_input_only``.)
                    raise HTTPException(413, TOO_BIG)
            return message

        await self.app(scope, receive_at_most, send)
