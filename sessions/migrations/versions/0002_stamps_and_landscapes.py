"""Version stamps on stored results (jobs, profiles, episodes) and the landscapes table.

Rows made before this revision keep no stamp (NULL: made before stamps).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-14
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

STAMPED = ("jobs", "profiles", "episodes")
STAMP_LENGTH = 128  # as exogait.stamp.STAMP_LENGTH when this revision was written


def upgrade() -> None:
    for table in STAMPED:
        op.add_column(table, sa.Column("stamp", sa.String(length=STAMP_LENGTH), nullable=True))
    op.create_table(
        "landscapes",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("key", sa.String(length=64), nullable=False),
        sa.Column("stamp", sa.String(length=STAMP_LENGTH), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.Column("cost", sa.JSON(), nullable=False),
        sa.Column("m", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_landscapes")),
        sa.UniqueConstraint("key", name=op.f("uq_landscapes_key")),
    )


def downgrade() -> None:
    op.drop_table("landscapes")
    for table in STAMPED:
        with op.batch_alter_table(table) as batch:  # SQLite drops a column by a table copy
            batch.drop_column("stamp")
