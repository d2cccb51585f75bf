"""Can these trials make a dataset that trains?  Counts per class per task kind, before anything is built.

The segments come from backend.analysis.segmenting.trial_segments (cut and labelled once per trial and
labeller setting, then reused), so a preview followed by a build cuts each trial only once.

Minimum (MIN_PER_CLASS): every task kind of the dataset needs at least 4 intentional and 4 unintentional
segments.  Both halves of the stratified split then hold at least 2 of each class: the training half needs
both classes (every classifier fits one model per class), the validation half needs both for an ROC curve.
A split by subject also needs at least 2 subjects (one side each).

Never mixed silently (`mixing`): a selection whose trials come from more than one cohort (virtual subjects of
other seeds, presets or a sweep's other stiffness) or more than one protocol is refused, naming them, unless
the request picks the cohorts / the protocol or asks to mix them.
"""

from __future__ import annotations

from sqlalchemy import select

from backend.analysis.segmenting import label_settings, trial_segments
from backend.analysis.selection import TrialFilter, select_origins, select_trials
from backend.db.engine import Store
from backend.db.models import Cohort, Protocol

MIN_PER_CLASS = 4
KIND_NAMES = {"path": "path-following", "target": "target-reaching"}


def counts(store: Store, flt: TrialFilter, margin: float | None) -> dict:
    """{kind: {trials, segments, intentional, unintentional, subjects}} for the kinds the filter asks for."""
    by_kind = select_trials(store, flt)
    kinds = [flt.task_kind] if flt.task_kind else list(KIND_NAMES)
    settings = label_settings(margin)
    out = {}
    for kind in kinds:
        ids = by_kind.get(kind, [])
        segs = [seg for tid in ids for seg in trial_segments(store, tid, settings)]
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


def origins(store: Store, flt: TrialFilter) -> dict:
    """Where the selected trials come from: {"cohorts": [{id, name, trials}], "protocols": [...]} (id None:
    trials of no cohort / no known protocol)."""
    counts: dict[str, dict] = {"cohorts": {}, "protocols": {}}
    for rows in select_origins(store, flt).values():
        for _tid, cohort, protocol in rows:
            for key, v in (("cohorts", cohort), ("protocols", protocol)):
                counts[key][v] = counts[key].get(v, 0) + 1
    with store.session() as s:
        names = {
            "cohorts": dict(
                s.execute(
                    select(Cohort.id, Cohort.name).where(Cohort.id.in_([c for c in counts["cohorts"] if c]))
                ).all()
            ),
            "protocols": dict(
                s.execute(
                    select(Protocol.id, Protocol.name).where(Protocol.id.in_([p for p in counts["protocols"] if p]))
                ).all()
            ),
        }
    return {
        key: [
            {"id": k, "name": names[key].get(k) if k is not None else None, "trials": n}
            for k, n in sorted(c.items(), key=lambda kv: (kv[0] is None, kv[0] or 0))
        ]
        for key, c in counts.items()
    }


def _listed(items: list[dict], what: str) -> str:
    shown = [f"{it['name'] or f'no {what}'} ({it['trials']} trials)" for it in items[:4]]
    return ", ".join(shown) + (f" and {len(items) - 4} more" if len(items) > 4 else "")


def mixing(found: dict, flt: TrialFilter) -> list[tuple[str, str]]:
    """(field, reason) when the selection spans several cohorts or protocols and did not ask to mix them."""
    if flt.mix:
        return []
    out = []
    cohorts = [c for c in found.get("cohorts", []) if c["id"] is not None]
    if len(cohorts) > 1 and not flt.cohorts:
        out.append(
            (
                "cohorts",
                f"the selected trials come from {len(cohorts)} cohorts: {_listed(cohorts, 'cohort')}; pick the "
                'cohort(s) to use, or tick "mix cohorts and protocols"',
            )
        )
    protocols = found.get("protocols", [])
    if len(protocols) > 1 and flt.protocol_id is None:
        out.append(
            (
                "protocol_id",
                f"the selected trials come from {len(protocols)} protocols: {_listed(protocols, 'protocol')}; "
                'pick one, or tick "mix cohorts and protocols"',
            )
        )
    return out
