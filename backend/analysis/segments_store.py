"""Segments in the store (table `segments`): cut and labelled from a stored trial by models.segments /
models.labels, written with their samples, read back as `models.segments.Segment` (with `id` set).

Row: trial_id, start, end, t_start, t_end, label, truth; `meta` = subject, task kind, labeller settings;
`data` = an .npz (no pickle) of the per-sample arrays force, penetration, tip, element, intent, device (the
device signals of models.device_signals; absent in segments stored before they existed).
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from sqlalchemy import delete, select

from backend.db.engine import Store
from backend.db.models import SegmentRow
from backend.db.samples import read_trial
from models.labels import LabelSettings, geometry_from_meta, label_segments
from models.segments import Segment, segments_from_trial

ARRAYS = ("force", "penetration", "tip", "element", "intent", "device")


def _pack(seg: Segment) -> bytes:
    buf = io.BytesIO()
    arrays = {k: np.asarray(getattr(seg, k)) for k in ARRAYS if getattr(seg, k) is not None}
    np.savez(buf, allow_pickle=True, **arrays)  # numpy's default, spelled out: else the stub matches **arrays to it
    return buf.getvalue()


def _unpack(row: SegmentRow) -> Segment:
    if row.data is None:
        raise ValueError(f"segment {row.id}: stored without its arrays")
    with np.load(io.BytesIO(row.data), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = row.meta or {}
    return Segment(
        trial_id=row.trial_id,
        subject=meta.get("subject", ""),
        task_kind=meta.get("task_kind", ""),
        start=row.start,
        end=row.end,
        t_start=row.t_start,
        t_end=row.t_end,
        label=row.label if row.label is not None else 0,
        truth=row.truth,
        id=row.id,
        extra={"labeller": meta.get("labeller", {})},
        force=arrays["force"],  # _pack always stores these two (a Segment cannot lack them)
        penetration=arrays["penetration"],
        tip=arrays.get("tip"),
        element=arrays.get("element"),
        intent=arrays.get("intent"),
        device=arrays.get("device"),
    )


def save_segments(store: Store, segments: Sequence[Segment], settings: LabelSettings | None = None) -> list[int]:
    """Insert the segments (one transaction); sets and returns their ids."""
    rows = [
        SegmentRow(
            trial_id=s.trial_id,
            start=s.start,
            end=s.end,
            t_start=s.t_start,
            t_end=s.t_end,
            label=s.label,
            truth=s.truth,
            data=_pack(s),
            meta={"subject": s.subject, "task_kind": s.task_kind, "labeller": settings.to_dict() if settings else {}},
        )
        for s in segments
    ]
    with store.session() as s, s.begin():
        s.add_all(rows)
        s.flush()
        ids = [r.id for r in rows]
    for seg, i in zip(segments, ids):
        seg.id = i
    return ids


def segment_trial(store: Store, trial_id: int, settings: LabelSettings = LabelSettings()) -> list[Segment]:
    """Cut, label and store the segments of a stored trial, replacing any stored before."""
    samples, meta = read_trial(store, trial_id)
    meta = {**meta, "subject": meta.get("subject_code") or ""}
    segs = segments_from_trial(samples, meta)
    if segs:
        label_segments(segs, geometry_from_meta(meta), settings)
    with store.session() as s, s.begin():
        s.execute(delete(SegmentRow).where(SegmentRow.trial_id == trial_id))
    save_segments(store, segs, settings)
    return segs


def load_segments(
    store: Store, ids: Sequence[int] | None = None, trial_ids: Sequence[int] | None = None
) -> list[Segment]:
    """Stored segments by id (in the order given) or by trial (in trial, start order)."""
    q = select(SegmentRow)
    if ids is not None:
        q = q.where(SegmentRow.id.in_([int(i) for i in ids]))
    if trial_ids is not None:
        q = q.where(SegmentRow.trial_id.in_([int(i) for i in trial_ids]))
    with store.session() as s:
        rows = s.scalars(q.order_by(SegmentRow.trial_id, SegmentRow.start)).all()
    segs = [_unpack(r) for r in rows]
    if ids is not None:
        by_id = {seg.id: seg for seg in segs}
        missing = [i for i in ids if int(i) not in by_id]
        if missing:
            raise KeyError(f"segment_ids: no segment {missing[0]}")
        segs = [by_id[int(i)] for i in ids]
    return segs
