"""Users and their API tokens.

Every account change is in the audit log (entity ``user``, no acting user: the ``exogait
users`` command makes them), never with a token or its hash.

A token is ``secrets.token_urlsafe(32)`` (43 characters, 256 bits), shown once by
``create_user`` or ``rotate_token`` and stored only as its SHA-256 hex digest. ``authenticate``
hashes the presented token and looks the digest up (a unique index), so the time it takes does
not depend on how much of a token is right; a revoked token authenticates nobody.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from exogait.sessions import audit, validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Conflict, NotFound
from exogait.sessions.tables import ROLES, User, utcnow

MAX_TOKEN_LENGTH = 512


def hash_token(token: str) -> str:
    """The SHA-256 hex digest under which a token is stored."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def new_token() -> str:
    return secrets.token_urlsafe(32)


def create_user(db: Database, name: str, role: str) -> tuple[User, str]:
    """Add a user; return it and its plain token (the only time the token is seen)."""
    validate.slug("name", name)
    validate.choice("role", role, ROLES)
    token = new_token()
    try:
        with db.write() as session:
            # Case aside too: "Alice" beside "alice" is one person typed twice, or a trap.
            taken = session.scalar(select(User.name).where(func.lower(User.name) == name.lower()))
            if taken is not None:
                same = "" if taken == name else f" (as {taken!r})"
                raise Conflict(f"a user named {name!r} already exists{same}")
            user = User(name=name, role=role, token_hash=hash_token(token), created_at=utcnow())
            session.add(user)
            session.flush()  # its id, for the audit row
            audit.record(session, None, "user", user.id, "create", None, _account(user))
    except IntegrityError:  # a concurrent create_user of the same name
        raise Conflict(f"a user named {name!r} already exists") from None
    return user, token


def authenticate(db: Database, token: object) -> User | None:
    """The user whose valid (not revoked) token this is, else None."""
    if not isinstance(token, str) or not token or len(token) > MAX_TOKEN_LENGTH:
        return None
    digest = hash_token(token)
    with db.read() as session:
        user = session.scalar(select(User).where(User.token_hash == digest))
    if user is None or not hmac.compare_digest(user.token_hash, digest):
        return None
    return None if user.revoked_at is not None else user


def get_user(db: Database, user_id: int) -> User | None:
    validate.identifier("user_id", user_id)
    with db.read() as session:
        return session.get(User, user_id)


def get_user_by_name(db: Database, name: str) -> User | None:
    validate.slug("name", name)
    with db.read() as session:
        return session.scalar(select(User).where(User.name == name))


def list_users(db: Database) -> list[User]:
    """Every user, revoked ones included, oldest first."""
    with db.read() as session:
        return list(session.scalars(select(User).order_by(User.id)))


def revoke_token(db: Database, name: str) -> User:
    """Make the user's token unusable from now on (idempotent; the first time is kept)."""
    validate.slug("name", name)
    with db.write() as session:
        user = session.scalar(select(User).where(User.name == name).with_for_update())
        if user is None:
            raise NotFound(f"no user named {name!r}")
        if user.revoked_at is None:
            old = _account(user)
            user.revoked_at = utcnow()
            audit.record(session, None, "user", user.id, "revoke", old, _account(user))
    return user


def rotate_token(db: Database, name: str) -> tuple[User, str]:
    """Give the user a new token (also after a revocation); the old one stops working."""
    validate.slug("name", name)
    token = new_token()
    with db.write() as session:
        user = session.scalar(select(User).where(User.name == name).with_for_update())
        if user is None:
            raise NotFound(f"no user named {name!r}")
        old = _account(user)
        user.token_hash = hash_token(token)
        user.revoked_at = None
        audit.record(session, None, "user", user.id, "token", old, _account(user))
    return user, token


def _account(user: User) -> dict[str, object]:
    """What the audit log keeps of an account: never its token's hash."""
    revoked = user.revoked_at
    return {"name": user.name, "role": user.role,
            "revoked_at": None if revoked is None else revoked.isoformat()}  # fmt: skip
