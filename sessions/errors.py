"""The exceptions of the storage layer; the API maps them to HTTP answers.

``Invalid`` and ``Conflict`` are also ``ValueError`` (bad input), ``NotFound`` is a
``LookupError``. Every message names what was wrong.
"""

from __future__ import annotations

from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout


class SessionsError(Exception):
    """Base of every error raised on purpose by ``exogait.sessions``."""


class DatabaseGone(SessionsError):
    """The database is no longer the one opened: the SQLite file was deleted or replaced
    under it (its connections would go on writing into the vanished file, and a new one
    would start an empty one), or it holds no schema of this version. ``public`` says so
    without names or paths, for clients."""

    def __init__(self, message: str, public: str) -> None:
        super().__init__(message)
        self.public = public


DATABASE_UNAVAILABLE: tuple[type[Exception], ...] = (OperationalError, PoolTimeout, DatabaseGone)
"""What a storage call raises when the database cannot be reached, went away, or stayed busy
past the timeouts (HTTP 503: the request may be tried again), or is no longer the one opened
(``DatabaseGone``: a 503 too, but nothing comes back until an administrator restores it)."""
RETRY_AFTER_S = 30
"""How long a client is asked to wait (HTTP Retry-After, s) after a 503 of an unreachable
database, or a 429 of a full job queue."""


class Invalid(SessionsError, ValueError):
    """An argument is out of range, of the wrong type or unknown (HTTP 422)."""


class Conflict(SessionsError, ValueError):
    """The request contradicts what is stored: a duplicate name, a forbidden transition (409)."""


class NotFound(SessionsError, LookupError):
    """No such row, or not one the acting user may see (HTTP 404)."""


class Forbidden(SessionsError, PermissionError):
    """The acting user's role does not allow this (HTTP 403)."""
