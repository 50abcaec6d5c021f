"""The live view's viser server: one per ``exogait serve``, on 127.0.0.1 only.

Browsers never reach it directly: the API server's ``/live/`` route signs them in and proxies
the page and the websocket (``exogait.web.proxy``). For each websocket it proxies, the API
server issues a one-time ticket naming the sign-in (``sessions.signins``) and passes it to
viser in a request header; a connection that arrives without a valid ticket (someone on this
machine bypassing the proxy) is shown a sign-in notice and nothing of any patient.
"""

from __future__ import annotations

import contextlib
import errno
import io
import logging
import secrets
import threading
import time
import warnings

import viser

from exogait.sessions import Database, signins
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.landscape_cache import LandscapeCache
from exogait.sessions.queue import JobQueue
from exogait.web.panels.tab import LiveContext
from exogait.web.session import LiveSession

log = logging.getLogger("exogait.web")

TICKET_HEADER = "X-Exogait-Ticket"
TICKET_TTL_S = 30.0
SIGNIN_CHECK_S = 5.0
"""How often the open tabs' sign-ins are checked: a tab whose sign-in ended (signed out in
another tab, expired, its token revoked or replaced) is emptied within this time, not left
showing a patient on a clinic computer until someone touches a control."""


class LiveView:
    """The viser server, the tickets of proxied connections and the session of each tab."""

    def __init__(self, db: Database, jobs: JobQueue, port: int = 0) -> None:
        self.ctx = LiveContext(db=db, jobs=jobs, landscapes=LandscapeCache(jobs.walk, db))
        # A tab that closes mid-frame: viser warns of every update still in flight for it.
        warnings.filterwarnings("ignore", message="Queued a .* on a closed connection")
        self._tickets: dict[str, tuple[signins.Signed, float]] = {}
        self._sessions: dict[int, LiveSession] = {}
        self._building: set[int] = set()  # clients whose session is being made
        self._gone: set[int] = set()  # ... and which left meanwhile
        self._lock = threading.Lock()
        # viser prints its own address on start; browsers must not be sent there (it is the
        # unauthenticated side of the proxy), so the banner is swallowed.
        with contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        if port and self.server.get_port() != port:  # viser took the next free port instead
            self.server.stop()
            raise OSError(errno.EADDRINUSE, f"the live view's port {port} is taken")
        self.server.gui.configure_theme(show_share_button=False)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._closing = threading.Event()
        self._checker = threading.Thread(
            target=self._check_signins, name="exogait-signins", daemon=True
        )
        self._checker.start()

    def _check_signins(self) -> None:
        while not self._closing.wait(SIGNIN_CHECK_S):
            for session in self.sessions:
                try:
                    if signins.still_valid(self.ctx.db, session.signin_id):
                        continue
                except DATABASE_UNAVAILABLE:
                    break  # checked again once the database is back
                with self._lock:
                    self._sessions = {c: s for c, s in self._sessions.items() if s is not session}
                try:
                    session.signed_out()
                except Exception:
                    log.exception("could not empty a signed-out tab")

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def sessions(self) -> list[LiveSession]:
        with self._lock:
            return list(self._sessions.values())

    def issue_ticket(self, signed: signins.Signed) -> str:
        """A one-time ticket for the next websocket the proxy opens for this sign-in."""
        ticket = secrets.token_urlsafe(24)
        now = time.monotonic()
        with self._lock:
            for key, (_, at) in list(self._tickets.items()):
                if now - at > TICKET_TTL_S:
                    del self._tickets[key]
            self._tickets[ticket] = (signed, now)
        return ticket

    def _redeem(self, ticket: str | None) -> signins.Signed | None:
        if not ticket:
            return None
        with self._lock:
            entry = self._tickets.pop(ticket, None)
        if entry is None or time.monotonic() - entry[1] > TICKET_TTL_S:
            return None
        return entry[0]

    def _ticket_of(self, client: viser.ClientHandle) -> str | None:
        # viser keeps each client's websocket connection, whose opening request carries the
        # proxy's header; it has no public accessor for the request (viser 1.1).
        connections = getattr(self.server._websock_server, "_live_connections", {})
        connection = connections.get(client.client_id)
        request = getattr(connection, "request", None)
        return None if request is None else request.headers.get(TICKET_HEADER)

    def _connect(self, client: viser.ClientHandle) -> None:
        signed = self._redeem(self._ticket_of(client))
        # Checked again: the sign-in may have ended between the proxy's check and now.
        try:
            valid = signed is not None and signins.still_valid(self.ctx.db, signed.signin_id)
        except DATABASE_UNAVAILABLE:
            client.gui.add_markdown("**The database is unreachable.** Reload the page in a "
                                    "moment.")  # fmt: skip
            return
        if signed is None or not valid:
            client.gui.add_markdown(
                "**Sign in first.** Open the live view through the exogait server's `/live/` "
                "page and sign in with your API token."
            )
            return
        cid = client.client_id
        with self._lock:
            self._building.add(cid)
        try:
            session = LiveSession(self.ctx, client, signed)
        except Exception:
            log.exception("could not open a live session")
            client.gui.add_markdown("**The live view could not start; the error is logged.**")
            session = None
        with self._lock:
            self._building.discard(cid)
            gone = cid in self._gone
            self._gone.discard(cid)
            if session is not None and not gone:
                self._sessions[cid] = session
        if session is not None and gone:  # the tab closed while its session was being built
            session.close()

    def _disconnect(self, client: viser.ClientHandle) -> None:
        cid = client.client_id
        with self._lock:
            session = self._sessions.pop(cid, None)
            if session is None and cid in self._building:
                self._gone.add(cid)
        if session is not None:
            session.close()

    def close(self) -> None:
        self._closing.set()
        for session in self.sessions:
            session.close()
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
