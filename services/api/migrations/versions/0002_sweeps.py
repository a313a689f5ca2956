"""sweeps and their runs

Revision ID: 0002_sweeps
Revises: 0001
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

from services.api.models import UTC

revision = "0002_sweeps"
down_revision = "0001"
branch_labels = None
depends_on = None

Json = sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql")


def upgrade() -> None:
    op.create_table(
        "sweeps",
        sa.Column("id", sa.String(length=63), nullable=False),
        sa.Column("created", UTC(), nullable=False),
        sa.Column("updated", UTC(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("runs", sa.Integer(), nullable=False),
        sa.Column("spec", Json, nullable=False),
        sa.Column("base", Json, nullable=False),
        sa.Column("out_dir", sa.Text(), nullable=False),
        sa.Column("report", Json, nullable=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_sweeps")),
    )
    op.create_index("ix_sweeps_created_id", "sweeps", ["created", "id"])
    op.create_index(op.f("ix_sweeps_status"), "sweeps", ["status"])
    op.create_table(
        "sweep_runs",
        sa.Column("sweep_id", sa.String(length=63), nullable=False),
        sa.Column("idx", sa.Integer(), nullable=False),
        sa.Column("mission_id", sa.String(length=63), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("dispersed", Json, nullable=False),
        sa.Column("spec", Json, nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("reason", sa.String(length=32), nullable=True),
        sa.Column("verdict", sa.String(length=24), nullable=True),
        sa.Column("detail", sa.Text(), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("passed", sa.Boolean(), nullable=True),
        sa.Column("drift_deg", sa.Float(), nullable=True),
        sa.Column("drift_mm", sa.Float(), nullable=True),
        sa.Column("min_clearance", sa.Float(), nullable=True),
        sa.Column("wall_time", sa.Float(), nullable=True),
        sa.Column("worker", sa.String(length=255), nullable=False),
        sa.Column("recording", sa.Text(), nullable=True),
        sa.Column("summary", Json, nullable=True),
        sa.Column("updated", UTC(), nullable=False),
        sa.ForeignKeyConstraint(["sweep_id"], ["sweeps.id"],
                                name=op.f("fk_sweep_runs_sweep_id_sweeps"), ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("sweep_id", "idx", name=op.f("pk_sweep_runs")),
        sa.UniqueConstraint("mission_id", name=op.f("uq_sweep_runs_mission_id")),
    )
    op.create_index(op.f("ix_sweep_runs_status"), "sweep_runs", ["status"])


def downgrade() -> None:
    op.drop_index(op.f("ix_sweep_runs_status"), table_name="sweep_runs")
    op.drop_table("sweep_runs")
    op.drop_index(op.f("ix_sweeps_status"), table_name="sweeps")
    op.drop_index("ix_sweeps_created_id", table_name="sweeps")
    op.drop_table("sweeps")
