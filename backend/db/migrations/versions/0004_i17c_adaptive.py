"""Live recognition: `protocol_tasks.adaptive` (the model, Sp and policy attached to a protocol item) and the
table `trial_adaptive` (the recogniser's channels of a live adaptive trial).

Revision ID: 0004_i17c
Revises: 0003_i18s
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004_i17c"
down_revision: str | None = "0003_i18s"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("protocol_tasks") as batch:
        batch.add_column(sa.Column("adaptive", sa.JSON(), nullable=True))
    op.create_table(
        "trial_adaptive",
        sa.Column("trial_id", sa.Integer(), sa.ForeignKey("trials.id", ondelete="CASCADE"), primary_key=True),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("encoding", sa.String(length=32), nullable=False),
        sa.Column("meta", sa.JSON(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )


def downgrade() -> None:
    op.drop_table("trial_adaptive")
    with op.batch_alter_table("protocol_tasks") as batch:
        batch.drop_column("adaptive")
