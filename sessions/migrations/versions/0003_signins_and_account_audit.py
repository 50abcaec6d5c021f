"""The live view's sign-ins, and user accounts in the audit log.

``signins`` is the server side of the live view's cookie (which held the API token before).
The audit log records account changes too (entity ``user``), which the ``exogait users``
command makes on the server's machine with no user acting: their ``actor_id`` is NULL.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-14
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "signins",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("secret_hash", sa.String(length=64), nullable=False),
        sa.Column("token_hash", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("expires_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("ended_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("patient_id", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(["user_id"], ["users.id"], name=op.f("fk_signins_user_id_users")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_signins")),
        sa.UniqueConstraint("secret_hash", name=op.f("uq_signins_secret_hash")),
    )
    op.create_index(op.f("ix_signins_user_id"), "signins", ["user_id"])
    # SQLite changes a constraint by copying the table.
    with op.batch_alter_table("audit_log", recreate="auto") as batch:
        batch.alter_column("actor_id", existing_type=sa.Integer(), nullable=True)
        batch.drop_constraint(op.f("ck_audit_log_entity"), type_="check")
        batch.create_check_constraint("entity", "entity IN ('patient', 'profile', 'user')")


def downgrade() -> None:
    # The schema before it cannot hold account changes: their rows go.
    op.execute("DELETE FROM audit_log WHERE entity = 'user' OR actor_id IS NULL")
    with op.batch_alter_table("audit_log", recreate="auto") as batch:
        batch.drop_constraint(op.f("ck_audit_log_entity"), type_="check")
        batch.create_check_constraint("entity", "entity IN ('patient', 'profile')")
        batch.alter_column("actor_id", existing_type=sa.Integer(), nullable=False)
    op.drop_index(op.f("ix_signins_user_id"), table_name="signins")
    op.drop_table("signins")
