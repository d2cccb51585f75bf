"""Segments of selected trials: a trial's stored segments (backend.analysis.segments_store) are reused when
they were labelled with the same labeller settings; otherwise the trial is cut and labelled again and the new
segments are stored beside the old ones (never deleting segments an older dataset refers to)."""

from __future__ import annotations

from collections.abc import Sequence

from backend.analysis.progress import Progress, no_progress
from backend.analysis.segments_store import load_segments, save_segments
from backend.db.engine import Store
from backend.db.samples import read_trial
from models.labels import LabelSettings, geometry_from_meta, label_segments
from models.segments import segments_from_trial


def trial_segments(store: Store, trial_id: int, settings) -> list:
    """Labelled, stored segments of one trial for these labeller settings (cut and stored if needed)."""
    wanted = settings.to_dict()
    stored = [seg for seg in load_segments(store, trial_ids=[trial_id]) if seg.extra.get("labeller") == wanted]
    if stored:
        return stored
    samples, meta = read_trial(store, trial_id)
    segs = segments_from_trial(samples, {**meta, "subject": meta.get("subject_code") or ""})
    if segs:
        label_segments(segs, geometry_from_meta(meta), settings)
        save_segments(store, segs, settings)
    return segs


def label_settings(margin: float | None):
    return LabelSettings() if margin is None else LabelSettings(margin=margin)


def segments_of_trials(
    store: Store,
    trial_ids: Sequence[int],
    margin: float | None = None,
    progress: Progress = no_progress,
    *,
    span: tuple[float, float] = (0.0, 1.0),
) -> list:
    settings = label_settings(margin)
    out = []
    for i, tid in enumerate(trial_ids):
        out += trial_segments(store, tid, settings)
        progress(span[0] + (span[1] - span[0]) * (i + 1) / len(trial_ids), f"segments of trial {tid}")
    return out
