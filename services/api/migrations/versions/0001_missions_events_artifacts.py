"""missions, events, artifacts

Revision ID: 0001
Revises:
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

from services.api.models import UTC

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

Json = sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql")


def upgrade() -> None:
    op.create_table(
        "missions",
        sa.Column("id", sa.String(length=63), nullable=False),
        sa.Column("created", UTC(), nullable=False),
        sa.Column("updated", UTC(), nullable=False),
        sa.Column("origin", sa.String(length=8), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("reason", sa.String(length=32), nullable=True),
        sa.Column("detail", sa.Text(), nullable=False),
        sa.Column("verdict", sa.String(length=24), nullable=True),
        sa.Column("robot", sa.String(length=255), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("spec", Json, nullable=False),
        sa.Column("spec_hash", sa.String(length=64), nullable=False),
        sa.Column("request_hash", sa.String(length=64), nullable=True),
        sa.Column("idempotency_key", sa.String(length=255), nullable=True),
        sa.Column("holder", sa.String(length=255), nullable=True),
        sa.Column("sim_time", sa.Float(), nullable=True),
        sa.Column("last_seq", sa.Integer(), nullable=False),
        sa.Column("acknowledged", sa.Boolean(), nullable=False),
        sa.Column("cancel_requested", UTC(), nullable=True),
        sa.Column("started", UTC(), nullable=True),
        sa.Column("ended", UTC(), nullable=True),
        sa.Column("summary", Json, nullable=True),
        sa.Column("collision", Json, nullable=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_missions")),
        sa.UniqueConstraint("idempotency_key", name=op.f("uq_missions_idempotency_key")),
    )
    op.create_index("ix_missions_created_id", "missions", ["created", "id"])
    op.create_index(op.f("ix_missions_robot"), "missions", ["robot"])
    op.create_index(op.f("ix_missions_status"), "missions", ["status"])
    op.create_index(op.f("ix_missions_verdict"), "missions", ["verdict"])

    op.create_table(
        "artifacts",
        sa.Column("mission_id", sa.String(length=63), nullable=False),
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("path", sa.Text(), nullable=False),
        sa.Column("media_type", sa.String(length=64), nullable=False),
        sa.Column("size", sa.BigInteger(), nullable=False),
        sa.Column("created", UTC(), nullable=False),
        sa.ForeignKeyConstraint(["mission_id"], ["missions.id"],
                                name=op.f("fk_artifacts_mission_id_missions"), ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("mission_id", "name", name=op.f("pk_artifacts")),
    )
    op.create_table(
        "mission_events",
        sa.Column("id", sa.BigInteger().with_variant(sa.Integer(), "sqlite"), autoincrement=True,
                  nullable=False),
        sa.Column("mission_id", sa.String(length=63), nullable=False),
        sa.Column("seq", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=16), nullable=False),
        sa.Column("service", sa.String(length=255), nullable=False),
        sa.Column("wall_time", sa.Float(), nullable=False),
        sa.Column("sim_time", sa.Float(), nullable=True),
        sa.Column("reason", sa.String(length=32), nullable=True),
        sa.Column("detail", sa.Text(), nullable=False),
        sa.Column("verdict", sa.String(length=24), nullable=True),
        sa.Column("fingerprint", sa.String(length=64), nullable=False),
        sa.Column("received", UTC(), nullable=False),
        sa.ForeignKeyConstraint(["mission_id"], ["missions.id"],
                                name=op.f("fk_mission_events_mission_id_missions"), ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_events")),
        sa.UniqueConstraint("mission_id", "fingerprint", name="uq_mission_events_mission_fingerprint"),
        sa.UniqueConstraint("mission_id", "seq", name="uq_mission_events_mission_seq"),
    )


def downgrade() -> None:
    op.drop_table("mission_events")
    op.drop_table("artifacts")
    op.drop_index(op.f("ix_missions_verdict"), table_name="missions")
    op.drop_index(op.f("ix_missions_status"), table_name="missions")
    op.drop_index(op.f("ix_missions_robot"), table_name="missions")
    op.drop_index("ix_missions_created_id", table_name="missions")
    op.drop_table("missions")
