"""Jobs and report files belong to the lab, not to one station (issue 29 §2): table `jobs` (every station's
background jobs with status, progress, owner, target and heartbeat) and the report files in the store
(`report_blobs`, content-addressed bytes; `report_files`, a report's file names → blobs).

Revision ID: 0006_i29j
Revises: 0005_i17b
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006_i29j"
down_revision: str | None = "0005_i17b"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "jobs",
        sa.Column("id", sa.String(length=32), primary_key=True),
        sa.Column("kind", sa.String(length=40), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("progress", sa.Float(), nullable=False),
        sa.Column("message", sa.Text(), nullable=False),
        sa.Column("result", sa.JSON(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("target", sa.JSON(), nullable=False),
        sa.Column("station", sa.String(length=200), nullable=False),
        sa.Column("owner", sa.String(length=64), nullable=False),
        sa.Column("cancel_by", sa.String(length=200), nullable=True),
        sa.Column("created", sa.Float(), nullable=False),
        sa.Column("finished", sa.Float(), nullable=True),
        sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=True),
    )
    for column in ("kind", "status", "owner", "created"):
        op.create_index(f"ix_jobs_{column}", "jobs", [column])
    op.create_table(
        "report_blobs",
        sa.Column("sha256", sa.String(length=64), primary_key=True),
        sa.Column("size", sa.Integer(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
    )
    op.create_table(
        "report_files",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("report_id", sa.Integer(), sa.ForeignKey("reports.id", ondelete="CASCADE"), nullable=False),
        sa.Column("name", sa.String(length=500), nullable=False),
        sa.Column("media_type", sa.String(length=100), nullable=False),
        sa.Column(
            "sha256", sa.String(length=64), sa.ForeignKey("report_blobs.sha256", ondelete="RESTRICT"), nullable=False
        ),
        sa.UniqueConstraint("report_id", "name"),
    )
    op.create_index("ix_report_files_report_id", "report_files", ["report_id"])
    op.create_index("ix_report_files_sha256", "report_files", ["sha256"])


def downgrade() -> None:
    op.drop_table("report_files")
    op.drop_table("report_blobs")
    op.drop_table("jobs")
