"""Subject links expire: sessions.link_expires_at (NULL = created_at + ACLAB_SUBJECT_LINK_DAYS).

Revision ID: 0002_i14
Revises: 0002_i13
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002_i14"
down_revision: str | None = "0002_i13"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("sessions") as batch:
        batch.add_column(sa.Column("link_expires_at", sa.DateTime(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("sessions") as batch:
        batch.drop_column("link_expires_at")
