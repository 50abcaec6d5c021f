"""The ORM tables (SQLAlchemy 2 typed declarative). ``migrations/`` creates the same schema.

Timestamps are timezone-aware UTC datetimes (SQLite stores them as naive UTC). JSON columns
hold plain JSON values (no NaN or infinity). Rows handed out by the repository functions are
detached snapshots: reading their attributes is fine, changing them stores nothing.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    DateTime,
    Dialect,
    Double,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
    inspect,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column
from sqlalchemy.types import TypeDecorator

from exogait.sessions.stamp import STAMP_LENGTH

if TYPE_CHECKING:
    from exogait.models.learning import LearnSpec
    from exogait.models.patient import Patient as Body

ROLES = ("clinician", "admin")
JOB_KINDS = ("learn",)
JOB_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled", "interrupted")
AUDIT_ENTITIES = ("patient", "profile", "user")

NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> datetime:
    """Now, as a timezone-aware UTC datetime."""
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend; naive datetimes are refused."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("timestamps must be timezone-aware")
        value = value.astimezone(UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def _in(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {datetime: UTCDateTime(), dict[str, Any]: JSON(), float: Double()}


class User(Base):
    """A clinician or an admin; the API token is kept only as its SHA-256 hex digest."""

    __tablename__ = "users"
    __table_args__ = (CheckConstraint(_in("role", ROLES), name="role"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    revoked_at: Mapped[datetime | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    @property
    def is_admin(self) -> bool:
        return self.role == "admin"

    def __repr__(self) -> str:
        return f"User(id={self.id}, name={self.name!r}, role={self.role!r})"


class SignIn(Base):
    """A live-view sign-in: the server side of a browser's cookie (``sessions.signins``).

    The cookie holds a random secret, stored only as its SHA-256 hex digest; ``token_hash``
    is the user's token digest at sign-in, so rotating or revoking the token ends it."""

    __tablename__ = "signins"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    secret_hash: Mapped[str] = mapped_column(String(64), unique=True)
    token_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime]
    ended_at: Mapped[datetime | None]
    # The patient the live view last showed for it: a tab reopened (or reconnected after a
    # server restart) comes back to that patient. Not a foreign key: a patient is never
    # deleted outright, and one no longer the user's is simply not offered.
    patient_id: Mapped[int | None]


class Patient(Base):
    """A patient, known only by a pseudonymous code unique per owning clinician."""

    __tablename__ = "patients"
    __table_args__ = (
        UniqueConstraint("owner_id", "code"),
        CheckConstraint("mass_kg > 0", name="mass_positive"),
        CheckConstraint("height_m > 0", name="height_positive"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    code: Mapped[str] = mapped_column(String(64))
    mass_kg: Mapped[float]
    height_m: Mapped[float]
    thigh_length_m: Mapped[float | None]
    shank_length_m: Mapped[float | None]
    notes: Mapped[str] = mapped_column(Text)
    deleted_at: Mapped[datetime | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    @property
    def deleted(self) -> bool:
        return self.deleted_at is not None

    def body(self) -> Body:
        """This patient's body as ``exogait.models.patient.Patient`` (for episodes and jobs)."""
        from exogait.models.patient import Patient as Body

        return Body(
            mass_kg=self.mass_kg,
            height_m=self.height_m,
            thigh_length_m=self.thigh_length_m,
            shank_length_m=self.shank_length_m,
        )

    def __repr__(self) -> str:
        return f"Patient(id={self.id}, owner_id={self.owner_id}, code={self.code!r})"


class Job(Base):
    """A learning job: its spec, status, one history entry per update and the last checkpoint."""

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint(_in("kind", JOB_KINDS), name="kind"),
        CheckConstraint(_in("status", JOB_STATUSES), name="status"),
        Index(None, "status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    patient_id: Mapped[int | None] = mapped_column(ForeignKey("patients.id"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    spec: Mapped[dict[str, Any]]
    status: Mapped[str] = mapped_column(String(16))
    history: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    checkpoint: Mapped[dict[str, Any] | None]
    result: Mapped[dict[str, Any] | None]
    error: Mapped[str | None] = mapped_column(Text)
    stamp: Mapped[str | None] = mapped_column(String(STAMP_LENGTH))  # None: made before stamps
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]

    def learn_spec(self) -> LearnSpec:
        """The spec as ``exogait.models.learning.LearnSpec``."""
        from exogait.models.learning import LearnSpec

        return LearnSpec.from_dict(self.spec)

    def __repr__(self) -> str:
        # A listing may leave the history out (``jobs.list_jobs``): never load it for a repr.
        updates = "?" if "history" in inspect(self).unloaded else len(self.history)
        return f"Job(id={self.id}, status={self.status!r}, updates={updates})"


class Profile(Base):
    """One version of a patient's gait parameters. Append-only: only ``is_active`` changes."""

    __tablename__ = "profiles"
    __table_args__ = (
        UniqueConstraint("patient_id", "version"),
        CheckConstraint("version >= 1", name="version_positive"),
        # at most one active version per patient; the functions keep it exactly one
        Index(
            "uq_profiles_one_active",
            "patient_id",
            unique=True,
            sqlite_where=text("is_active"),
            postgresql_where=text("is_active"),
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    version: Mapped[int]
    k: Mapped[float]
    t: Mapped[float]
    slope_deg: Mapped[float]
    w1: Mapped[float]
    w2: Mapped[float]
    w3: Mapped[float]
    w4: Mapped[float] = mapped_column(server_default="0")  # 0 for versions of eq. (7)'s days
    gait: Mapped[dict[str, Any]]
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id"))
    created_by: Mapped[int] = mapped_column(ForeignKey("users.id"))
    stamp: Mapped[str | None] = mapped_column(String(STAMP_LENGTH))  # its job's, or the saver's
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    is_active: Mapped[bool] = mapped_column(Boolean)

    @property
    def weights(self) -> tuple[float, float, float, float]:
        return (self.w1, self.w2, self.w3, self.w4)

    def __repr__(self) -> str:
        return (
            f"Profile(id={self.id}, patient_id={self.patient_id}, version={self.version}, "
            f"active={self.is_active})"
        )


class Episode(Base):
    """One episode walked on request: its spec and its metrics."""

    __tablename__ = "episodes"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    patient_id: Mapped[int | None] = mapped_column(ForeignKey("patients.id"), index=True)
    spec: Mapped[dict[str, Any]]
    metrics: Mapped[dict[str, Any]]
    stamp: Mapped[str | None] = mapped_column(String(STAMP_LENGTH))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Landscape(Base):
    """A cost landscape already walked: found by its key, a hash of its spec and the stamp
    of the software that walked it (a new version of the science walks it afresh)."""

    __tablename__ = "landscapes"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    key: Mapped[str] = mapped_column(String(64), unique=True)
    stamp: Mapped[str] = mapped_column(String(STAMP_LENGTH))
    spec: Mapped[dict[str, Any]]
    cost: Mapped[list[list[float]]] = mapped_column(JSON)
    m: Mapped[list[list[int]]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class AuditEntry(Base):
    """Who changed which patient, profile or user account, when, from what to what.

    ``actor_id`` is NULL for what the ``exogait users`` command did on the server's machine
    (no user acts there: whoever may run it holds the database)."""

    __tablename__ = "audit_log"
    __table_args__ = (
        CheckConstraint(_in("entity", AUDIT_ENTITIES), name="entity"),
        Index(None, "entity", "entity_id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    actor_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    at: Mapped[datetime] = mapped_column(default=utcnow)
    entity: Mapped[str] = mapped_column(String(16))
    entity_id: Mapped[int]
    action: Mapped[str] = mapped_column(String(16))
    old: Mapped[dict[str, Any] | None]
    new: Mapped[dict[str, Any] | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
