"""Can these trials make a dataset that trains?  Counts per class per task kind, before anything is built.

The segments come from backend.analysis.training.trial_segments (cut and labelled once per trial and
labeller setting, then reused), so a preview followed by a build cuts each trial only once.

Minimum (MIN_PER_CLASS): every task kind of the dataset needs at least 4 intentional and 4 unintentional
segments.  Both halves of the stratified split then hold at least 2 of each class: the training half needs
both classes (every classifier fits one model per class), the validation half needs both for an ROC curve.
A split by subject also needs at least 2 subjects (one side each).
"""

from __future__ import annotations

from backend.analysis.training import TrialFilter, label_settings, select_trials, trial_segments

MIN_PER_CLASS = 4
KIND_NAMES = {"path": "path-following", "target": "target-reaching"}


def counts(database, flt: TrialFilter, margin: float | None) -> dict:
    """{kind: {trials, segments, intentional, unintentional, subjects}} for the kinds the filter asks for."""
    by_kind = select_trials(database, flt)
    kinds = [flt.task_kind] if flt.task_kind else list(KIND_NAMES)
    settings = label_settings(margin)
    out = {}
    for kind in kinds:
        ids = by_kind.get(kind, [])
        segs = [seg for tid in ids for seg in trial_segments(database, tid, settings)]
        out[kind] = {
            "trials": len(ids),
            "segments": len(segs),
            "intentional": sum(seg.label == 1 for seg in segs),
            "unintentional": sum(seg.label == -1 for seg in segs),
            "subjects": len({seg.subject for seg in segs}),
        }
    return out


def problems(by_kind: dict, method: str, selection_field: str = "source") -> list[tuple[str, str]]:
    """(field, reason) for each task kind that cannot make a dataset that trains; empty when all can.
    Too few segments are blamed on `selection_field` (the input that chose the trials)."""
    out = []
    for kind, c in by_kind.items():
        name = KIND_NAMES[kind]
        if c["trials"] == 0:
            out.append(
                ("task_kind", f"no completed {name} trials match; pick the other task type or other subjects/source")
            )
            continue
        short = [f"{c[k]} {k}" for k in ("intentional", "unintentional") if c[k] < MIN_PER_CLASS]
        if short:
            out.append(
                (
                    selection_field,
                    f"the {name} trials hold {', '.join(short)} segment(s); a dataset that trains needs "
                    f"≥ {MIN_PER_CLASS} of each class",
                )
            )
        elif method == "subject" and c["subjects"] < 2:
            out.append(
                ("method", f"the {name} segments come from {c['subjects']} subject(s); a split by subject needs ≥ 2")
            )
    return out
