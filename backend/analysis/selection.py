"""Trial selection: completed trials filtered by task kind, subject codes, source, cohorts, protocol and/or
explicit ids (a trial's protocol is its session's or its cohort's); trials whose input-quality record
carries a flag (trials.flagged) are left out unless the filter says `include_flagged` — the dataset records
that choice and the ids it left out.  A selection that spans several cohorts or protocols is refused
unless it asks to `mix` them (backend/analysis/dataset_check.py `mixing`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sqlalchemy import select

from backend.db.engine import Store
from backend.db.models import Cohort, Subject, SubjectSession, Trial, TrialStatus

TASK_KINDS = ("path", "target")


@dataclass
class TrialFilter:
    task_kind: str | None = None  # None = both kinds
    subjects: Sequence[str] | None = None  # subject codes
    source: str | None = None
    trial_ids: Sequence[int] | None = None
    include_flagged: bool = False
    cohorts: Sequence[int] | None = None  # cohort ids (virtual trials)
    protocol_id: int | None = None  # the protocol of the trials' session or cohort
    mix: bool = False  # trials of several cohorts / protocols in one dataset, asked for

    def to_dict(self) -> dict:
        return {
            "task_kind": self.task_kind,
            "subjects": list(self.subjects) if self.subjects else None,
            "source": self.source,
            "trial_ids": list(self.trial_ids) if self.trial_ids else None,
            "include_flagged": bool(self.include_flagged),
            "cohorts": list(self.cohorts) if self.cohorts else None,
            "protocol_id": self.protocol_id,
            "mix": bool(self.mix),
        }


def select_trials(store: Store, flt: TrialFilter, flagged: bool | None = None) -> dict[str, list[int]]:
    """Completed trials matching the filter, by task kind: {"path": [ids], "target": [ids]}; flagged
    trials only with `include_flagged` (`flagged` = True/False: only those, whatever the filter says)."""
    return {k: [t for t, _, _ in v] for k, v in select_origins(store, flt, flagged).items()}


def select_origins(store: Store, flt: TrialFilter, flagged: bool | None = None) -> dict[str, list[tuple]]:
    """As select_trials, each trial with where it came from: {kind: [(trial id, cohort id, protocol id)]}."""
    with store.session() as s:
        q = (
            select(
                Trial.id, Trial.task_snapshot, Subject.code, Trial.cohort_id, SubjectSession.protocol_id, Cohort.params
            )
            .outerjoin(Subject, Subject.id == Trial.subject_id)
            .outerjoin(SubjectSession, SubjectSession.id == Trial.session_id)
            .outerjoin(Cohort, Cohort.id == Trial.cohort_id)
            .where(Trial.status == TrialStatus.COMPLETED)
            .order_by(Trial.id)
        )
        if flt.cohorts:
            q = q.where(Trial.cohort_id.in_([int(c) for c in flt.cohorts]))
        if flagged is not None:
            q = q.where(Trial.flagged.is_(flagged))
        elif not flt.include_flagged:
            q = q.where(Trial.flagged.is_(False))
        if flt.source:
            q = q.where(Trial.source == flt.source)
        if flt.trial_ids:
            q = q.where(Trial.id.in_([int(i) for i in flt.trial_ids]))
        if flt.subjects:
            q = q.where(Subject.code.in_(list(flt.subjects)))
        rows = s.execute(q).all()
    out: dict[str, list[tuple]] = {k: [] for k in TASK_KINDS}
    for tid, snap, _code, cohort, session_protocol, cohort_params in rows:
        kind = (snap or {}).get("kind")
        protocol = session_protocol if session_protocol is not None else (cohort_params or {}).get("protocol_id")
        if flt.protocol_id is not None and protocol != flt.protocol_id:
            continue
        if kind in out and (flt.task_kind in (None, kind)):
            out[kind].append((int(tid), cohort, protocol))
    return {k: v for k, v in out.items() if v}
