"""events: attempt and attempts (a mission flown again when its kinematics instance died)

Revision ID: 0003_event_attempts
Revises: 0002_sweeps
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003_event_attempts"
down_revision = "0002_sweeps"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("mission_events") as batch:  # SQLite alters by copying the table
        batch.add_column(sa.Column("attempt", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("attempts", sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("mission_events") as batch:
        batch.drop_column("attempts")
        batch.drop_column("attempt")
