"""``/live/`` on the API server: sign in with an API token, then the viser page and websocket.

Signing in with an API token opens a sign-in on the server (``sessions.signins``: 12 hours,
ended by Sign out or by revoking or replacing the token). Its random secret, never the token,
goes into an HttpOnly, SameSite=Strict cookie: scripts cannot read it, other sites cannot send
it, and it is Secure when the request came over HTTPS. Without a valid cookie the page is a
sign-in form, every other path under ``/live/`` answers 401 and the websocket is refused:
nothing of the view or of any patient is served. With one, the page and its websocket are
proxied to the viser server on 127.0.0.1; viser's client derives its websocket address from
the page's, so both live at ``/live/``.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import html
import logging
from collections.abc import Awaitable, Callable
from typing import Any
from urllib.parse import parse_qs

import httpx
import websockets.asyncio.client
import websockets.exceptions
from fastapi import APIRouter, Request, WebSocket
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from exogait.sessions import signins
from exogait.sessions import users as user_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE, RETRY_AFTER_S, DatabaseGone
from exogait.web.live import TICKET_HEADER, LiveView

log = logging.getLogger("exogait.web")

COOKIE = "exogait_live"
COOKIE_MAX_AGE_S = int(signins.SIGNIN_TTL.total_seconds())
MAX_FORM_BYTES = 4096
UPSTREAM_TIMEOUT_S = 10.0
"""Longest wait for viser's server to answer a page request."""

SIGN_IN_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>exogait live view: sign in</title>
<style>body{{font-family:system-ui,sans-serif;max-width:28rem;margin:4rem auto;padding:0 1rem}}
input{{width:100%;padding:.5rem;margin:.5rem 0;box-sizing:border-box}}
button{{padding:.5rem 1.5rem}} .error{{color:#b00}}</style></head>
<body><h1>exogait live view</h1>
<p>Sign in with your API token (<code>exogait users add NAME</code> prints it once).</p>
{error}
<form method="post" action="/live/signin">
<label for="token">API token</label>
<input id="token" name="token" type="password" autocomplete="current-password" required>
<button type="submit">Sign in</button></form></body></html>
"""

SIGN_OUT_BUTTON = (
    '<form method="post" action="/live/signout" style="position:fixed;left:8px;bottom:8px;'
    'z-index:1000;margin:0"><button type="submit" id="exogait-signout">Sign out</button></form>'
)


def sign_in_page(
    error: str | None = None, status: int = 200, notice: str | None = None
) -> HTMLResponse:
    message = f'<p class="error" role="alert">{html.escape(error)}</p>' if error else ""
    if notice:
        message += f'<p role="status">{html.escape(notice)}</p>'
    return HTMLResponse(SIGN_IN_PAGE.format(error=message), status_code=status)


DATABASE_AWAY = "The database is unavailable; try again in a moment."


def _in_words_while_the_database_is_away(
    route: Callable[..., Awaitable[Response]],
) -> Callable[..., Awaitable[Response]]:
    """``route`` answering a browser in words while the database is away: the sign-in page
    saying so (a line of text for an asset), never the API's JSON error."""

    @functools.wraps(route)
    async def answered(*args: Any, **kwargs: Any) -> Response:
        try:
            return await route(*args, **kwargs)
        except DATABASE_UNAVAILABLE as exc:
            gone = isinstance(exc, DatabaseGone)  # nothing comes back by waiting
            if gone:  # logged once, as the API logs it
                kwargs["request"].app.state.report_gone(exc)
            else:
                log.warning("live view: the database is unavailable: %s", str(exc).splitlines()[0])
            text = exc.public if gone else DATABASE_AWAY
            headers = {} if gone else {"Retry-After": str(RETRY_AFTER_S)}
            if kwargs.get("path", "") in ("", "index.html"):  # a page, or a sign-in form
                response: Response = sign_in_page(text, 503)
                response.headers.update(headers)
                return response
            return Response(text, 503, headers=headers, media_type="text/plain")

    return answered


def _state(conn: Request | WebSocket) -> Any:
    return conn.app.state.exogait


async def signed_in(conn: Request | WebSocket) -> signins.Signed | None:
    """The sign-in of the request's live-view cookie, if it is still valid."""
    secret = conn.cookies.get(COOKIE)
    if not secret:
        return None
    return await run_in_threadpool(signins.signed_in, _state(conn).db, secret)


def _cookie_options(request: Request) -> dict[str, Any]:
    # Set and deleted alike: a browser matches a cookie to delete by its path.
    return {"path": "/live", "httponly": True, "samesite": "strict",
            "secure": request.url.scheme == "https"}  # fmt: skip


def _upstream(request: Request) -> httpx.AsyncClient:
    """The app's one client for viser's server: a client per request would build its
    connection pool (and TLS context) again for every page and asset."""
    state = request.app.state
    client = getattr(state, "live_http", None)
    if client is None:
        client = state.live_http = httpx.AsyncClient(timeout=UPSTREAM_TIMEOUT_S)
    return client


async def close_upstream(app: Any) -> None:
    """Close the client of ``_upstream`` (at the app's shutdown)."""
    client = getattr(app.state, "live_http", None)
    if client is not None:
        await client.aclose()


def _live(conn: Request | WebSocket) -> LiveView | None:
    """The live view, unless this server has none, or lost its database to another server
    (its tabs could only act on a database another server serves)."""
    state = _state(conn)
    return None if getattr(state, "lease_lost", None) else getattr(state, "live", None)


def live_router() -> APIRouter:
    router = APIRouter()

    @router.get("/live", include_in_schema=False)
    async def live_root() -> RedirectResponse:
        return RedirectResponse("/live/", status_code=308)

    @router.post("/live/signin", include_in_schema=False)
    @_in_words_while_the_database_is_away
    async def sign_in(request: Request) -> Response:
        body = await request.body()
        if len(body) > MAX_FORM_BYTES:
            return sign_in_page("That is not a token.", 400)
        token = (parse_qs(body.decode("utf-8", "replace")).get("token") or [""])[0].strip()
        user = await run_in_threadpool(user_store.authenticate, _state(request).db, token)
        client = request.client.host if request.client else "?"
        if getattr(_state(request), "lease_lost", None):  # no sign-in on a database lost
            return sign_in_page("This server no longer serves its database; try again once "
                                "an administrator has restarted it.", 503)  # fmt: skip
        if user is None:
            log.warning("live view: a sign-in from %s with an invalid or revoked token", client)
            return sign_in_page("That token is not valid (unknown or revoked).", 401)
        secret = await run_in_threadpool(signins.sign_in, _state(request).db, user)
        log.info("live view: %s signed in from %s", user.name, client)
        response = RedirectResponse("/live/", status_code=303)
        response.set_cookie(COOKIE, secret, max_age=COOKIE_MAX_AGE_S, **_cookie_options(request))
        return response

    @router.post("/live/signout", include_in_schema=False)
    @_in_words_while_the_database_is_away
    async def sign_out(request: Request) -> Response:
        # Ended on the server: the cookie, wherever it was copied to, opens nothing more.
        await run_in_threadpool(signins.sign_out, _state(request).db, request.cookies.get(COOKIE))
        log.info("live view: signed out from %s", request.client.host if request.client else "?")
        response = RedirectResponse("/live/?signed-out", status_code=303)
        response.delete_cookie(COOKIE, **_cookie_options(request))
        return response

    @router.get("/live/{path:path}", include_in_schema=False)
    @_in_words_while_the_database_is_away
    async def page(path: str, request: Request) -> Response:
        if await signed_in(request) is None:
            if path in ("", "index.html"):
                out = "signed-out" in request.query_params
                return sign_in_page(notice="You have signed out." if out else None)
            return Response("sign in at /live/", status_code=401, media_type="text/plain")
        live = _live(request)
        if live is None:
            return Response("the live view is not running", 503, media_type="text/plain")
        try:
            upstream = await _upstream(request).get(f"http://127.0.0.1:{live.port}/{path}")
        except httpx.TransportError:
            # viser's server is gone or stuck: say so, as for a live view that never started.
            return Response("the live view is not reachable", 503, media_type="text/plain")
        media_type = upstream.headers.get("content-type", "application/octet-stream")
        content = upstream.content
        if path in ("", "index.html") and upstream.status_code == 200:
            content = content.replace(b"</body>", SIGN_OUT_BUTTON.encode() + b"</body>", 1)
        headers = {"Cache-Control": "no-store"}
        return Response(content, upstream.status_code, headers=headers, media_type=media_type)

    # viser's client drops the trailing slash of the page's path for its websocket.
    @router.websocket("/live")
    @router.websocket("/live/")
    async def socket(ws: WebSocket) -> None:
        signed = await signed_in(ws)
        live = _live(ws)
        if signed is None or live is None:
            await ws.close(code=1008)  # before accept: the handshake is refused (403)
            return
        protocols = [
            p.strip() for p in ws.headers.get("sec-websocket-protocol", "").split(",") if p.strip()
        ]
        try:
            upstream = await websockets.asyncio.client.connect(
                f"ws://127.0.0.1:{live.port}/",
                subprotocols=protocols or None,  # type: ignore[arg-type]
                additional_headers={TICKET_HEADER: live.issue_ticket(signed)},
                max_size=None,
                open_timeout=10,
                # Loopback: compressing for this hop would cost viser a deflate and us an
                # inflate of every frame, which the browser's own hop then deflates again.
                compression=None,
            )
        except (OSError, websockets.exceptions.WebSocketException):
            await ws.close(code=1011)
            return
        await ws.accept(subprotocol=upstream.subprotocol)
        await _pump(ws, upstream)

    return router


async def _pump(ws: WebSocket, upstream: websockets.asyncio.client.ClientConnection) -> None:
    """Relay frames both ways until either side closes."""

    async def down() -> None:
        async for message in upstream:
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_text(message)

    async def up() -> None:
        while True:
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            if message.get("bytes") is not None:
                await upstream.send(message["bytes"])
            elif message.get("text") is not None:
                await upstream.send(message["text"])

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(
                asyncio.CancelledError, WebSocketDisconnect, websockets.exceptions.ConnectionClosed
            ):
                await task
        await upstream.close()
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await ws.close()
