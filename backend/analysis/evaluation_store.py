"""Evaluations of fitted models on their dataset's validation half, stored in table `evaluations`.

`data` holds an .npz: the ClassifierEvaluation as JSON, the score matrix, labels and segment keys (so the
confusion matrices and the report can be rebuilt without scoring again); `meta` a summary (classifier,
AUC at the ROC times, t_min rows) for listings.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence

import numpy as np
from sqlalchemy import select

from backend.analysis.datasets import load_dataset
from backend.analysis.datasets_store import load_fitted_model
from backend.analysis.progress import Progress
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from backend.db.models import Evaluation, FittedModel
from models.evaluation import ClassifierEvaluation, default_times, evaluate_classifier


def _pack(e: ClassifierEvaluation, scores: np.ndarray, labels: np.ndarray, keys: Sequence[str]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(
        buf, evaluation=np.array(json.dumps(e.to_dict())), scores=scores, labels=labels, keys=np.array(list(keys))
    )
    return buf.getvalue()


def unpack(data: bytes) -> tuple[ClassifierEvaluation, np.ndarray, np.ndarray, list[str]]:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return (
            ClassifierEvaluation.from_dict(json.loads(str(z["evaluation"]))),
            z["scores"],
            z["labels"],
            [str(k) for k in z["keys"]],
        )


def summary(e: ClassifierEvaluation) -> dict:
    auc = {f"{t:g}": float(e.auc[int(np.argmin(np.abs(e.times - t)))]) for t in e.roc}
    return {
        "classifier": e.name,
        "auc": auc,
        "n_pos": e.n_pos,
        "n_neg": e.n_neg,
        "tmin": [
            {
                "sp_level": r.sp_level,
                "t": r.t,
                "se": r.se,
                "penetration": r.penetration,
                "reached": r.reached,
                "marked": r.marked,
            }
            for r in e.tmin
        ],
    }


def evaluate_models(
    progress: Progress,
    store: Store,
    model_ids: Sequence[int],
    t_max: float = 4.0,
    *,
    step: float = 0.035,
    cache: dict | None = None,
) -> dict:
    """Job: score each model's dataset validation half on the time grid and store the evaluation.
    `cache` (dataset id → loaded dataset) lets a caller that already loaded a dataset pass it on."""
    times = default_times(t_max, step)
    cache = {} if cache is None else cache
    out = []
    for i, mid in enumerate(model_ids):
        with store.session() as s:
            row = s.get(FittedModel, int(mid))
            if row is None:
                raise AnalysisError("model_ids", f"no fitted model {mid}")
            if row.dataset_id is None:  # its dataset was deleted (ondelete SET NULL): nothing to validate on
                raise AnalysisError("model_ids", f"fitted model {mid} has no dataset (deleted)")
            dataset_id, name = row.dataset_id, row.name
        if dataset_id not in cache:
            cache[dataset_id] = load_dataset(store, dataset_id)
        info, _, validation = cache[dataset_id]
        progress(i / len(model_ids), f"evaluating {name} on {len(validation)} validation segments")
        model = load_fitted_model(store, int(mid))
        e, scores = evaluate_classifier(model, validation, times)
        labels = np.array([s.label for s in validation])
        with store.session() as s, s.begin():
            ev = Evaluation(
                model_id=int(mid),
                dataset_id=dataset_id,
                meta={**summary(e), "t_max": t_max, "step": step, "model": name},
                data=_pack(e, scores, labels, [seg.key for seg in validation]),
            )
            s.add(ev)
            s.flush()
            out.append(ev.id)
    progress(1.0, f"{len(out)} evaluation(s) stored")
    return {"evaluation_ids": out}


def evaluation_info(row: Evaluation) -> dict:
    return {
        "id": row.id,
        "model_id": row.model_id,
        "dataset_id": row.dataset_id,
        **(row.meta or {}),
        "created_at": row.created_at.isoformat() if row.created_at else None,
    }


def latest_evaluation(store: Store, model_id: int) -> Evaluation | None:
    with store.session() as s:
        return s.scalars(
            select(Evaluation).where(Evaluation.model_id == int(model_id)).order_by(Evaluation.id.desc()).limit(1)
        ).first()
