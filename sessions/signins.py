"""Live-view sign-ins: what the browser's cookie stands for, kept on the server.

Signing in with an API token gives the browser a new random secret (``secrets.token_urlsafe``,
256 bits), never the token itself: a cookie copied off a clinic computer is worth one sign-in,
not the clinician's standing access to the REST API. The secret is stored only as its SHA-256
hex digest. A sign-in holds until it expires (``SIGNIN_TTL``), is ended (Sign out), or its
user's token is revoked or replaced (``users.revoke_token`` / ``rotate_token``): its row keeps
the token digest it was made with. Rows are kept ``SIGNIN_KEPT`` after they expire.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from datetime import timedelta

from sqlalchemy import delete, select

from exogait.sessions.db import Database
from exogait.sessions.tables import SignIn, User, utcnow
from exogait.sessions.users import MAX_TOKEN_LENGTH, hash_token

SIGNIN_TTL = timedelta(hours=12)
"""How long a live-view sign-in lasts: a clinic day, then the browser signs in again."""
SIGNIN_KEPT = timedelta(days=90)
"""How long an expired sign-in's row is kept (who signed in when), then deleted."""


@dataclass(frozen=True)
class Signed:
    """A valid sign-in: its id and its user."""

    signin_id: int
    user: User


def sign_in(db: Database, user: User) -> str:
    """A new sign-in for ``user`` (authenticated already); returns the cookie's secret."""
    secret = secrets.token_urlsafe(32)
    now = utcnow()
    with db.write() as session:
        session.execute(delete(SignIn).where(SignIn.expires_at < now - SIGNIN_KEPT))
        session.add(
            SignIn(
                user_id=user.id,
                secret_hash=hash_token(secret),
                token_hash=user.token_hash,
                created_at=now,
                expires_at=now + SIGNIN_TTL,
            )
        )
    return secret


def _plausible(secret: object) -> bool:
    """Worth looking up: a string, not empty, no longer than any token."""
    return isinstance(secret, str) and 0 < len(secret) <= MAX_TOKEN_LENGTH


def _valid(signin: SignIn | None, user: User | None) -> bool:
    return (
        signin is not None
        and user is not None
        and signin.ended_at is None
        and signin.expires_at > utcnow()
        and user.revoked_at is None
        and user.token_hash == signin.token_hash
    )


def signed_in(db: Database, secret: object) -> Signed | None:
    """The sign-in whose cookie holds ``secret``, if it is still valid."""
    if not _plausible(secret):
        return None
    with db.read() as session:
        row = session.execute(
            select(SignIn, User)
            .join(User, User.id == SignIn.user_id)
            .where(SignIn.secret_hash == hash_token(secret))
        ).first()
    if row is None or not _valid(row[0], row[1]):
        return None
    return Signed(row[0].id, row[1])


def still_valid(db: Database, signin_id: int) -> bool:
    """Whether the sign-in ``signin_id`` holds yet (an open tab checks before it acts)."""
    with db.read() as session:
        signin = session.get(SignIn, signin_id)
        user = None if signin is None else session.get(User, signin.user_id)
    return _valid(signin, user)


def shown_patient(db: Database, signin_id: int) -> int | None:
    """The patient the live view last showed under this sign-in (``show_patient``)."""
    with db.read() as session:
        signin = session.get(SignIn, signin_id)
    return None if signin is None else signin.patient_id


def show_patient(db: Database, signin_id: int, patient_id: int | None) -> None:
    """Remember the patient the live view shows under this sign-in."""
    with db.write() as session:
        signin = session.get(SignIn, signin_id, with_for_update=True)
        if signin is not None:
            signin.patient_id = patient_id


def sign_out(db: Database, secret: object) -> None:
    """End the sign-in whose cookie holds ``secret`` (nothing if there is none)."""
    if not _plausible(secret):
        return
    with db.write() as session:
        signin = session.scalar(
            select(SignIn).where(SignIn.secret_hash == hash_token(secret)).with_for_update()
        )
        if signin is not None and signin.ended_at is None:
            signin.ended_at = utcnow()
