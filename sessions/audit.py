"""The audit log: who changed which patient, profile or account, when, from what to what.

Rows are written by ``patients``, ``profiles`` and ``users`` in the same transaction as the
change they describe, so a change is never stored without its audit row (nor the other way
round). Actions: ``create``, ``update``, ``delete``, ``restore`` (patients), ``create``,
``activate`` and ``export`` (profiles: its gait cycle handed out for the exoskeleton, by whom
and when), ``create``, ``token`` (a new token) and ``revoke`` (users: made by the ``exogait
users`` command, with no acting user, ``actor`` None; never a token or its hash).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from exogait.sessions import validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Forbidden, Invalid
from exogait.sessions.tables import AUDIT_ENTITIES, AuditEntry, User, utcnow

ACTIONS = ("create", "update", "delete", "restore", "activate", "export", "token", "revoke")


def record(
    session: Session,
    actor: User | None,
    entity: str,
    entity_id: int,
    action: str,
    old: dict[str, Any] | None,
    new: dict[str, Any] | None,
) -> AuditEntry:
    """Add an audit row to the caller's open write transaction (``actor`` None: the
    ``exogait users`` command, for an account change)."""
    validate.choice("entity", entity, AUDIT_ENTITIES)
    validate.choice("action", action, ACTIONS)
    now = utcnow()
    entry = AuditEntry(
        actor_id=None if actor is None else actor.id,
        at=now,
        entity=entity,
        entity_id=entity_id,
        action=action,
        old=None if old is None else validate.json_object("old", old),
        new=None if new is None else validate.json_object("new", new),
        created_at=now,
    )
    session.add(entry)
    return entry


def read_log(db: Database, reader: User, **filters: Any) -> list[AuditEntry]:
    """``list_entries`` for a reader who must be an admin (``Forbidden`` otherwise): the log
    names every clinician's patients."""
    validate.actor(reader)
    if not reader.is_admin:
        raise Forbidden("only an admin may read the audit log")
    return list_entries(db, **filters)


def list_entries(
    db: Database,
    *,
    entity: str | None = None,
    entity_id: int | None = None,
    actor_id: int | None = None,
    after_id: int | None = None,
    limit: int | None = None,
) -> list[AuditEntry]:
    """Audit rows, oldest first, filtered by entity (and id) and actor; a page of them with
    ``after_id`` and ``limit``.

    No access control: for admins (``read_log``), or after the caller checked that the entity
    is visible.
    """
    query = select(AuditEntry).order_by(AuditEntry.id)
    if entity is not None:
        query = query.where(AuditEntry.entity == validate.choice("entity", entity, AUDIT_ENTITIES))
    if entity_id is not None:
        if entity is None:
            raise Invalid("entity_id needs entity")
        query = query.where(AuditEntry.entity_id == validate.identifier("entity_id", entity_id))
    if actor_id is not None:
        query = query.where(AuditEntry.actor_id == validate.identifier("actor_id", actor_id))
    query = validate.paged(query, AuditEntry.id, after_id, limit)
    with db.read() as session:
        return list(session.scalars(query))
