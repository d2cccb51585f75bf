"""Data-safety checks before a delete (issue 14).  Decision: a dataset does NOT keep its own copy of its
segments; instead a trial that a dataset uses cannot be deleted (409 naming the datasets), so a trained
dataset, its models and its report always describe the segments still in the store.  The default
protocol (thesis-default) cannot be deleted either: the default simulate and a fresh set-up rely on it."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.bootstrap import DEFAULT_PROTOCOL_NAME
from backend.db.models import Dataset, DatasetSegment, Protocol, SegmentRow


def datasets_using_trial(s: Session, trial_id: int) -> list[tuple[int, str]]:
    """(id, name) of every dataset holding a segment of trial `trial_id`."""
    q = (
        select(Dataset.id, Dataset.name)
        .join(DatasetSegment, DatasetSegment.dataset_id == Dataset.id)
        .join(SegmentRow, SegmentRow.id == DatasetSegment.segment_id)
        .where(SegmentRow.trial_id == trial_id)
        .distinct()
        .order_by(Dataset.id)
    )
    return [(i, n) for i, n in s.execute(q)]


def trial_delete_refusal(s: Session, trial_id: int) -> str | None:
    used = datasets_using_trial(s, trial_id)
    if not used:
        return None
    names = ", ".join(f"{i} ({n})" if n else str(i) for i, n in used[:20]) + (" …" if len(used) > 20 else "")
    return f"trial {trial_id} is used by dataset(s) {names}; delete those datasets first"


def protocol_delete_refusal(p: Protocol) -> str | None:
    if p.name == DEFAULT_PROTOCOL_NAME:
        return f"protocol {p.id} ({DEFAULT_PROTOCOL_NAME}) is the default protocol and cannot be deleted"
    return None
