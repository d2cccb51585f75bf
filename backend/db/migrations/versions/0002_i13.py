"""trial integrity: leases, one live trial per session, the input-quality record

Revision ID: 0002_i13
Revises: 0001
Create Date: 2026-12-17 15:40:00

Before the unique partial index is made, a session's older duplicate "running" trials (left by the bug
this fixes) are marked "interrupted": only its newest running trial stays live.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002_i13"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

LIVE = sa.text("status = 'running' AND session_id IS NOT NULL")


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("lease_owner", sa.String(length=64), nullable=True))
        batch_op.add_column(sa.Column("lease_until", sa.DateTime(timezone=True), nullable=True))
        batch_op.add_column(sa.Column("quality", sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column("flagged", sa.Boolean(), nullable=False, server_default=sa.false()))
    op.execute(
        "UPDATE trials SET status = 'interrupted' WHERE status = 'running' AND session_id IS NOT NULL "
        "AND id NOT IN (SELECT MAX(id) FROM trials WHERE status = 'running' AND session_id IS NOT NULL "
        "GROUP BY session_id)"
    )
    op.create_index(
        "ux_trials_live_session", "trials", ["session_id"], unique=True, sqlite_where=LIVE, postgresql_where=LIVE
    )


def downgrade() -> None:
    op.drop_index("ux_trials_live_session", table_name="trials")
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("flagged")
        batch_op.drop_column("quality")
        batch_op.drop_column("lease_until")
        batch_op.drop_column("lease_owner")
