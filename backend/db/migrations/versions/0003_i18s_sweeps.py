"""Sweeps: tables `sweeps` (a grid of task and population parameters) and `sweep_points` (one cohort plus
its analysis per grid point).

Revision ID: 0003_i18s
Revises: 0002_i14
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003_i18s"
down_revision: str | None = "0002_i14"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "sweeps",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("meta", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "sweep_points",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("sweep_id", sa.Integer(), sa.ForeignKey("sweeps.id", ondelete="CASCADE"), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("cohort_id", sa.Integer(), sa.ForeignKey("cohorts.id", ondelete="SET NULL"), nullable=True),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("results", sa.JSON(), nullable=False),
        sa.UniqueConstraint("sweep_id", "position"),
    )
    op.create_index("ix_sweep_points_sweep_id", "sweep_points", ["sweep_id"])
    op.create_index("ix_sweep_points_cohort_id", "sweep_points", ["cohort_id"])


def downgrade() -> None:
    op.drop_index("ix_sweep_points_cohort_id", table_name="sweep_points")
    op.drop_index("ix_sweep_points_sweep_id", table_name="sweep_points")
    op.drop_table("sweep_points")
    op.drop_table("sweeps")
