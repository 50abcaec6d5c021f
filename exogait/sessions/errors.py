"""The exceptions of the storage layer; the API maps them to HTTP answers.

``Invalid`` and ``Conflict`` are also ``ValueError`` (bad input), ``NotFound`` is a
``LookupError``. Every message names what was wrong.
"""

from __future__ import annotations

from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout

DATABASE_UNAVAILABLE: tuple[type[Exception], ...] = (OperationalError, PoolTimeout)
"""What a storage call raises when the database cannot be reached, went away, or stayed busy
past the timeouts (HTTP 503: the request may be tried again)."""


class SessionsError(Exception):
    """Base of every error raised on purpose by ``exogait.sessions``."""


class Invalid(SessionsError, ValueError):
    """An argument is out of range, of the wrong type or unknown (HTTP 422)."""


class Conflict(SessionsError, ValueError):
    """The request contradicts what is stored: a duplicate name, a forbidden transition (409)."""


class NotFound(SessionsError, LookupError):
    """No such row, or not one the acting user may see (HTTP 404)."""


class Forbidden(SessionsError, PermissionError):
    """The acting user's role does not allow this (HTTP 403)."""
