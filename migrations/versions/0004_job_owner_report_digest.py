"""jobs.owner_token_id (cancel ownership, per-token quotas) and reports.digest (no duplicate snapshots)

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-18 13:10:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("owner_token_id", sa.BigInteger().with_variant(sa.Integer(), "sqlite"), nullable=True)
        )
        batch_op.create_foreign_key(
            "fk_jobs_owner_token_id_tokens", "tokens", ["owner_token_id"], ["id"], ondelete="SET NULL"
        )
        batch_op.create_index("ix_jobs_owner", ["owner_token_id", "kind", "state"], unique=False)

    with op.batch_alter_table("reports", schema=None) as batch_op:
        batch_op.add_column(sa.Column("digest", sa.String(length=64), nullable=True))
        batch_op.create_index("ix_reports_digest", ["kind", "subject_id", "digest"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("reports", schema=None) as batch_op:
        batch_op.drop_index("ix_reports_digest")
        batch_op.drop_column("digest")

    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.drop_index("ix_jobs_owner")
        batch_op.drop_constraint("fk_jobs_owner_token_id_tokens", type_="foreignkey")
        batch_op.drop_column("owner_token_id")
