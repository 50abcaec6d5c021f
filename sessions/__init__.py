"""Persistence: users, patients, versioned parameter profiles, learning jobs and episodes.

SQLAlchemy 2 over SQLite (the embedded default, WAL mode) or PostgreSQL, with Alembic
migrations shipped in ``migrations/`` and applied by :func:`open_database`. Every write function
commits before it returns. Functions return detached snapshots of rows (``tables.py``);
change rows only through the functions of ``users``, ``patients``, ``profiles``, ``jobs``,
``episodes``. Every stored result carries the stamp of the software that made it
(``stamp``); walked cost landscapes are kept by ``landscapes``. This package imports
``exogait.models`` only, never ``web`` or ``server`` (``make lint`` checks it).
"""

from exogait.sessions.db import DEFAULT_SQLITE_PATH, ENV_VAR, Database, resolve_url
from exogait.sessions.errors import Conflict, Forbidden, Invalid, NotFound, SessionsError
from exogait.sessions.schema import migrate, open_database

__all__ = [
    "DEFAULT_SQLITE_PATH",
    "ENV_VAR",
    "Conflict",
    "Database",
    "Forbidden",
    "Invalid",
    "NotFound",
    "SessionsError",
    "migrate",
    "open_database",
    "resolve_url",
]
