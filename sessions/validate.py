"""Argument checks at the storage boundary: each raises ``Invalid`` naming the argument."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

from sqlalchemy import Select

from exogait.sessions.errors import Forbidden, Invalid
from exogait.sessions.tables import User

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._@-]{0,63}")
MAX_NOTES = 10_000
MAX_LIST = 1000
"""The most rows one list call returns when asked for a ``limit``."""


def identifier(name: str, value: object) -> int:
    """A row id: an int >= 1 (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise Invalid(f"{name} must be an integer id >= 1, got {value!r}")
    return value


def limit(value: object) -> int:
    """How many rows a list may return: an int in [1, MAX_LIST]."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_LIST:
        raise Invalid(f"limit must be an integer in [1, {MAX_LIST}], got {value!r}")
    return value


def paged(
    query: Select[Any], id_column: Any, after_id: int | None, at_most: int | None
) -> Select[Any]:
    """``query`` (ordered by ``id_column``) from the row after ``after_id``, at most
    ``at_most`` rows (a ``limit``); either may be None. ``Invalid`` names the bad one."""
    if after_id is not None:
        query = query.where(id_column > identifier("after_id", after_id))
    if at_most is not None:
        query = query.limit(limit(at_most))
    return query


def slug(name: str, value: object) -> str:
    """A user name or patient code: 1-64 of letters, digits and ``. _ @ -``, not blank."""
    if not isinstance(value, str) or not NAME_PATTERN.fullmatch(value):
        raise Invalid(
            f"{name} must be 1-64 characters of letters, digits and . _ @ - "
            f"(starting with a letter or digit), got {value!r}"
        )
    return value


def choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise Invalid(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return value


def number(name: str, value: object) -> float:
    """A finite real number (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise Invalid(f"{name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise Invalid(f"{name} must be finite, got {x}")
    return x


def text(name: str, value: object, max_length: int = MAX_NOTES) -> str:
    if not isinstance(value, str):
        raise Invalid(f"{name} must be a string, got {type(value).__name__}")
    if len(value) > max_length:
        raise Invalid(f"{name} must be at most {max_length} characters, got {len(value)}")
    if "\x00" in value:  # PostgreSQL cannot store it: refused on SQLite too, alike
        raise Invalid(f"{name} must not contain NUL characters (U+0000)")
    return value


def json_value(name: str, value: Any) -> Any:
    """A deep copy of ``value`` as plain JSON (tuples become lists); no NaN or infinity."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise Invalid(f"{name} must be JSON (finite numbers, string keys): {exc}") from None


def json_object(name: str, value: Any) -> dict[str, Any]:
    """A JSON object (a mapping with string keys), copied."""
    if not isinstance(value, Mapping):
        raise Invalid(f"{name} must be a JSON object, got {type(value).__name__}")
    return json_value(name, dict(value))


def actor(value: object) -> User:
    """The acting user: a ``User`` row, not revoked."""
    if not isinstance(value, User):
        raise Invalid(f"actor must be a User, got {type(value).__name__}")
    if value.revoked_at is not None:
        raise Forbidden(f"user {value.name!r} has a revoked token")
    return value


def model_error(exc: ValueError) -> Invalid:
    """A ``ValueError`` of ``exogait.models`` (which names the argument) as ``Invalid``."""
    return Invalid(str(exc))
