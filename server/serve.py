"""Running the app under uvicorn, as ``exogait serve`` does.

The listening sockets are bound before the app starts, so a server that cannot listen (the
port is taken, the host does not resolve) exits before it touches the database. On SIGINT or
SIGTERM the app's running job ends after its update in progress (``interrupted``, resumable)
and its event streams end at once; uvicorn would otherwise wait for every open stream to
finish before it stopped the app, and a learning job can stream for minutes.
"""

from __future__ import annotations

import logging
import socket
import time

import uvicorn
from fastapi import FastAPI

GRACEFUL_SHUTDOWN_S = 5
"""How long a stopping server lets requests in progress finish (an episode, a download)."""


class _Server(uvicorn.Server):
    async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
        # On the event loop, once uvicorn starts to stop: not in the signal handler, which
        # can interrupt this very thread while it holds the job queue's lock.
        state = getattr(self.config.app.state, "exogait", None)  # None before the app started
        if state is not None:
            state.stopping()
        await super().shutdown(sockets)


def listening_sockets(host: str, port: int) -> list[socket.socket]:
    """TCP sockets bound to every address of ``host`` at ``port`` (``localhost``: IPv4 and
    IPv6, as uvicorn binds them); ``OSError`` with the reason if one cannot be bound."""
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    sockets: list[socket.socket] = []
    try:
        for family, kind, proto, _, address in dict.fromkeys(infos):
            sock = socket.socket(family, kind, proto)
            sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            sock.bind(address)
    except OSError:
        for sock in sockets:
            sock.close()
        raise
    return sockets


LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def configure_logging() -> None:
    """The server's log on stderr: time (UTC, ISO 8601), level and source on each line;
    exogait's own at INFO (jobs queued, run and ended, live-view sign-ins), every library's
    at WARNING. Never a token: only user names and job ids are logged."""
    handler = logging.StreamHandler()
    formatter = logging.Formatter(LOG_FORMAT, datefmt="%Y-%m-%dT%H:%M:%SZ")
    formatter.converter = time.gmtime
    handler.setFormatter(formatter)
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(logging.WARNING)
    logging.getLogger("exogait").setLevel(logging.INFO)


def run(
    app: FastAPI, sockets: list[socket.socket], forwarded_allow_ips: list[str] | None = None
) -> None:
    """Serve ``app`` on the bound ``sockets`` until SIGINT or SIGTERM, trusting the
    X-Forwarded-* headers of ``forwarded_allow_ips`` only (default: 127.0.0.1)."""
    configure_logging()
    config = uvicorn.Config(
        app,
        log_level="warning",
        timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
        proxy_headers=True,
        forwarded_allow_ips=forwarded_allow_ips or ["127.0.0.1"],
    )
    _Server(config).run(sockets=sockets)
