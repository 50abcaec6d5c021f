"""Running the app under uvicorn, as ``exogait serve`` does.

The listening socket is bound before the app starts, so a server that cannot listen (the
port is taken, the host does not resolve) exits before it touches the database. On SIGINT or
SIGTERM the app's running job ends after its update in progress (``interrupted``, resumable)
and its event streams end at once; uvicorn would otherwise wait for every open stream to
finish before it stopped the app, and a learning job can stream for minutes.
"""

from __future__ import annotations

import socket
from types import FrameType

import uvicorn
from fastapi import FastAPI

GRACEFUL_SHUTDOWN_S = 5
"""How long a stopping server lets requests in progress finish (an episode, a download)."""


def listening_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to ``host``:``port``; ``OSError`` with the reason if it cannot be."""
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    return sock


class _Server(uvicorn.Server):
    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        state = getattr(self.config.app.state, "exogait", None)  # None before the app started
        if state is not None:
            state.stopping()
        super().handle_exit(sig, frame)


def run(app: FastAPI, sock: socket.socket) -> None:
    """Serve ``app`` on the bound ``sock`` until SIGINT or SIGTERM."""
    config = uvicorn.Config(app, log_level="warning", timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S)
    _Server(config).run(sockets=[sock])
