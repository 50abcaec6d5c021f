"""The fixture of the API's tests: ``api``, the app in process (``in_process``) on a copy of
each migrated database (``migrated_db_url``). Real HTTP, a real ``exogait serve``, is for
``test_serve_process.py``."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from serving import add_user

from .in_process import InProcess, in_process


@pytest.fixture
def api(migrated_db_url: str) -> Iterator[InProcess]:
    """The app on a copy of the session's migrated database (SQLite and PostgreSQL), no live
    view, with clients for alice and bob (clinicians) and root (an admin), and ``anonymous``."""
    db_url = migrated_db_url
    tokens = {
        "alice": add_user(db_url, "alice", "clinician"),
        "bob": add_user(db_url, "bob", "clinician"),
        "root": add_user(db_url, "root", "admin"),
    }
    with in_process(db_url, tokens) as started:
        yield started
