"""Counterbalanced fixed/adaptive blocks of a live protocol: `protocols.counterbalance` (PUT
/api/protocols/{id}/blocks) and `sessions.block_order` (the session's order, "fixed-adaptive" or
"adaptive-fixed", fixed when the session is created; null: the protocol's items once).

Revision ID: 0005_i17b
Revises: 0004_i17c
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005_i17b"
down_revision: str | None = "0004_i17c"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("protocols") as batch:
        batch.add_column(sa.Column("counterbalance", sa.Boolean(), nullable=False, server_default=sa.false()))
    with op.batch_alter_table("sessions") as batch:
        batch.add_column(sa.Column("block_order", sa.String(length=32), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("sessions") as batch:
        batch.drop_column("block_order")
    with op.batch_alter_table("protocols") as batch:
        batch.drop_column("counterbalance")
