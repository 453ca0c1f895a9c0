"""visits (a subject's sessions; trials belong to one) and deletions (the trail of admin deletes)

Existing trials are placed in one visit per subject, dated the day of the subject's first trial
upload and labelled "visit before visits existed", so that every trial has a visit.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-18 13:05:00
"""

from __future__ import annotations

from datetime import datetime

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

Id = sa.BigInteger().with_variant(sa.Integer(), "sqlite")
FIRST_LABEL = "visit before visits existed"


def upgrade() -> None:
    op.create_table(
        "visits",
        sa.Column("id", Id, nullable=False),
        sa.Column("subject_id", Id, nullable=False),
        sa.Column("visit_date", sa.Date(), nullable=False),
        sa.Column("label", sa.String(length=120), nullable=False),
        sa.Column("notes", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["subject_id"], ["subjects.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("visits", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_visits_subject_id"), ["subject_id"], unique=False)
    op.create_table(
        "deletions",
        sa.Column("id", Id, nullable=False),
        sa.Column("kind", sa.String(length=16), nullable=False),
        sa.Column("subject_code", sa.String(length=64), nullable=False),
        sa.Column("detail", sa.JSON(), nullable=False),
        sa.Column("token_id", Id, nullable=True),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("visit_id", Id, nullable=True))
        batch_op.create_index(batch_op.f("ix_trials_visit_id"), ["visit_id"], unique=False)
        batch_op.create_foreign_key(batch_op.f("fk_trials_visit_id_visits"), "visits", ["visit_id"], ["id"])
    _place_existing_trials()


def _place_existing_trials() -> None:
    connection = op.get_bind()
    rows = connection.execute(
        sa.text("SELECT subject_id, MIN(created_at) FROM trials GROUP BY subject_id")
    ).all()
    visits = sa.table(
        "visits",
        sa.column("id", Id),
        sa.column("subject_id", Id),
        sa.column("visit_date", sa.Date()),
        sa.column("label", sa.String()),
        sa.column("notes", sa.Text()),
        sa.column("created_at", sa.DateTime(timezone=True)),
    )
    for subject_id, first in rows:
        moment = datetime.fromisoformat(first) if isinstance(first, str) else first  # SQLite: text
        day = moment.date()
        connection.execute(
            visits.insert().values(
                subject_id=subject_id, visit_date=day, label=FIRST_LABEL, notes="", created_at=moment
            )
        )
        visit_id = connection.execute(
            sa.text("SELECT MAX(id) FROM visits WHERE subject_id = :s"), {"s": subject_id}
        ).scalar()
        connection.execute(
            sa.text("UPDATE trials SET visit_id = :v WHERE subject_id = :s"), {"v": visit_id, "s": subject_id}
        )


def downgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f("fk_trials_visit_id_visits"), type_="foreignkey")
        batch_op.drop_index(batch_op.f("ix_trials_visit_id"))
        batch_op.drop_column("visit_id")
    op.drop_table("deletions")
    with op.batch_alter_table("visits", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_visits_subject_id"))
    op.drop_table("visits")
