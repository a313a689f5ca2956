"""missions and events: activity (what a mission not ended is doing now: queued, waiting for a
collision service, flying, waiting for the check, waiting for its verdict)

Revision ID: 0005_activity
Revises: 0004_missions_status_origin
Create Date: 2026-12-25
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005_activity"
down_revision = "0004_missions_status_origin"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("missions") as batch:  # SQLite alters by copying the table
        batch.add_column(sa.Column("activity", sa.String(24), nullable=True))
    with op.batch_alter_table("mission_events") as batch:
        batch.add_column(sa.Column("activity", sa.String(24), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("mission_events") as batch:
        batch.drop_column("activity")
    with op.batch_alter_table("missions") as batch:
        batch.drop_column("activity")
