"""The API in process: ``create_app`` under Starlette's ``TestClient``, its lifespan run (the
database opened and migrated, the server lease taken, the job queue made: its worker
processes start when first needed), and clients that reach it."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from fastapi import FastAPI

from exogait.server.app import create_app

with warnings.catch_warnings():
    # Starlette would rather wrap httpx2 (not installed here); httpx works as well.
    warnings.filterwarnings("ignore", "Using `httpx` with `starlette.testclient`")
    from fastapi.testclient import TestClient


@dataclass
class InProcess:
    """A started app and the clients that reach it, all on one event loop (the lifespan's)."""

    app: FastAPI
    main: TestClient
    """The client whose ``with`` runs the lifespan (it has no token)."""
    clients: dict[str, TestClient] = field(default_factory=dict)
    """A client per user, with their token, and ``anonymous`` (``main``)."""
    made: list[TestClient] = field(default_factory=list)
    """Every client made by ``client``, closed with the app."""

    @property
    def state(self) -> Any:
        """The app's ``exogait.server.api.deps.State``."""
        return self.app.state.exogait

    def client(self, headers: dict[str, str] | None = None, cookies: Any = None) -> TestClient:
        """A new client of the app, with its own headers and cookies, on the app's loop."""
        # As an httpx.Client: redirects answered, not followed. Not entered (``with``): that
        # would start the app again. And on the lifespan's event loop: on a loop of its own
        # per request, the job queue's event streams (made for the app's loop) would not
        # reach it.
        client = TestClient(self.app, headers=headers, cookies=cookies, follow_redirects=False)
        client.portal = self.main.portal
        self.made.append(client)
        return client


@contextmanager
def in_process(db_url: str, tokens: dict[str, str], **options: Any) -> Iterator[InProcess]:
    """``create_app(db_url, **options)`` started, as `exogait serve --workers 2 --no-live`
    unless ``options`` say otherwise, with a client per user of ``tokens`` (name: token)
    and ``anonymous``; stopped at the end (``State.close``)."""
    app = create_app(db_url, **{"workers": 2, "live_port": None, **options})
    with TestClient(app, follow_redirects=False) as main:
        started = InProcess(app, main, {"anonymous": main})
        try:
            for name, token in tokens.items():
                started.clients[name] = started.client({"Authorization": f"Bearer {token}"})
            yield started
        finally:
            for client in started.made:
                client.close()
