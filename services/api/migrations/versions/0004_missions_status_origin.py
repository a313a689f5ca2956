"""missions: an index on (status, origin), which counts the missions waiting to fly from the
index alone (each admission counts them: without it, every waiting row was read, its spec too)

Revision ID: 0004_missions_status_origin
Revises: 0003_event_attempts
Create Date: 2026-12-25
"""

from __future__ import annotations

from alembic import op

revision = "0004_missions_status_origin"
down_revision = "0003_event_attempts"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_index("ix_missions_status_origin", "missions", ["status", "origin"])


def downgrade() -> None:
    op.drop_index("ix_missions_status_origin", table_name="missions")
