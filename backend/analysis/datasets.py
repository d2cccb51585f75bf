"""Datasets from trial filters, as a background job (backend/jobs.py): the selected trials
(backend.analysis.selection) → their labelled segments (backend.analysis.segmenting) → one dataset per task
kind, stratified or split by subject (models.datasets), stored through backend.analysis.datasets_store; this
module adds to the row's `meta` the filters, trial ids, sizes and labeller margin, and loads a stored
dataset back with its segments."""

from __future__ import annotations

import time

from backend.analysis import datasets_store
from backend.analysis.datasets_store import save_dataset
from backend.analysis.progress import Progress, no_progress
from backend.analysis.segmenting import label_settings, segments_of_trials
from backend.analysis.selection import TrialFilter, select_trials
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from backend.db.models import Dataset as DatasetRow
from models.datasets import make_dataset


def _sizes(segs) -> dict:
    return {"intentional": sum(s.label == 1 for s in segs), "unintentional": sum(s.label == -1 for s in segs)}


def build_datasets(
    progress: Progress,
    store: Store,
    filters: dict,
    method: str = "random",
    *,
    seed: int = 0,
    name: str | dict[str, str] = "",
    margin: float | None = None,
    meta: dict | None = None,
) -> dict:
    """Job: segments of the selected trials → one dataset per task kind (stratified or by-subject split);
    `meta` goes into each dataset's meta (a sweep's {"sweep": {"id", "point"}})."""
    flt = TrialFilter(**filters)
    by_kind = select_trials(store, flt)
    left_out = {} if flt.include_flagged else select_trials(store, flt, flagged=True)
    if not by_kind:
        raise AnalysisError("filters", "no completed trials match the filters")
    created, timings = [], {"segments": 0.0, "split": 0.0}
    for n, (kind, ids) in enumerate(sorted(by_kind.items())):
        span = (n / len(by_kind), (n + 0.8) / len(by_kind))
        t0 = time.perf_counter()
        segs = segments_of_trials(store, ids, margin, progress, span=span)
        t1 = time.perf_counter()
        timings["segments"] += t1 - t0
        if len(segs) < 2:
            raise AnalysisError("filters", f"the {kind} trials hold {len(segs)} segment(s); a dataset needs ≥ 2")
        ds = make_dataset(segs, kind, method, seed)
        ds.params = {"labeller": label_settings(margin).to_dict()}
        by_key = {s.key: s for s in segs}
        sizes = {
            "train": _sizes([by_key[k] for k in ds.train]),
            "validation": _sizes([by_key[k] for k in ds.validation]),
        }
        label = name.get(kind) if isinstance(name, dict) else name  # the API passes unique names per kind
        did = save_dataset(store, ds, label or f"{kind} {method} seed {seed}")
        with store.session() as s, s.begin():
            row = s.get_one(DatasetRow, did)  # saved just above
            row.meta = {
                **row.meta,
                "trial_ids": ids,
                "filters": flt.to_dict(),
                "sizes": sizes,
                "method": method,
                "seed": seed,
                "label_margin": margin,
                "include_flagged": bool(flt.include_flagged),
                "flagged_excluded": [] if flt.include_flagged else left_out.get(kind, []),
                **(meta or {}),
            }
        created.append({"id": did, "kind": kind, "sizes": sizes})
        timings["split"] += time.perf_counter() - t1
    progress(1.0, f"{len(created)} dataset(s) built")
    return {"datasets": created, "timings": timings}


def dataset_info(row: DatasetRow) -> dict:
    m = row.meta or {}
    return {
        "id": row.id,
        "name": row.name,
        "kind": row.kind,
        "method": m.get("method"),
        "seed": m.get("seed"),
        "sizes": m.get("sizes", {}),
        "filters": m.get("filters", {}),
        "n_trials": len(m.get("trial_ids", [])),
        "include_flagged": bool(m.get("include_flagged", False)),
        "flagged_excluded": m.get("flagged_excluded", []),
        "labeller": (m.get("dataset") or {}).get("params", {}).get("labeller"),
        "sweep": m.get("sweep"),
        "created_at": row.created_at.isoformat() if row.created_at else None,
    }


def load_dataset(
    store: Store, dataset_id: int, progress: Progress = no_progress, span: tuple[float, float] = (0.0, 1.0)
) -> tuple[dict, list, list]:
    """(dataset info, training segments, validation segments) of a stored dataset."""
    with store.session() as s:
        row = s.get(DatasetRow, int(dataset_id))
        if row is None:
            raise AnalysisError("dataset_id", f"no dataset {dataset_id}")
        info, meta = dataset_info(row), dict(row.meta or {})
    progress(span[0], f"loading dataset {dataset_id}")
    _, train, validation = datasets_store.load_dataset(store, dataset_id)
    if not info["sizes"]:
        info["sizes"] = {"train": _sizes(train), "validation": _sizes(validation)}
    info["label_margin"] = meta.get("label_margin")
    info["trial_ids"] = meta.get("trial_ids") or sorted({seg.trial_id for seg in train + validation})
    progress(span[1], f"dataset {dataset_id}: {len(train)} + {len(validation)} segments")
    return info, train, validation
