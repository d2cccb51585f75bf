"""Classifier training, as a background job (backend/jobs.py): each requested classifier (models.registry)
is fitted on a stored dataset's training half (backend.analysis.datasets.load_dataset) with its
hyper-parameters (the seed, the nets' training mode, explicit overrides) and stored through
datasets_store.save_fitted_model; the newest fitted model of each classifier of a dataset."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from sqlalchemy import select

from backend.analysis.datasets import load_dataset
from backend.analysis.datasets_store import save_fitted_model
from backend.analysis.progress import Progress
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from backend.db.models import FittedModel
from models.net_modes import DEFAULT_MODE
from models.registry import DEFAULT_CLASSIFIERS, create, get

NET_CLASSIFIERS = ("stnn", "spnn")
BASELINE_CLASSIFIERS = ("baseline", "contact_time")


def classifier_params(name: str, mode: str, seed: int, overrides: dict | None = None) -> dict:
    """Hyper-parameters of one classifier: the seed, the nets' training mode, then explicit overrides."""
    takes_seed = name not in BASELINE_CLASSIFIERS and "seed" in get(name).param_names()  # hmm_sprt: its HMMs'
    params: dict[str, object] = {"seed": int(seed)} if takes_seed else {}
    if name in NET_CLASSIFIERS:
        params["mode"] = mode
    return {**params, **((overrides or {}).get(name) or {})}


def check_params(classifiers: Sequence[str], params: dict | None) -> None:
    """An unknown hyper-parameter is an AnalysisError naming it, before any work."""
    for name in classifiers:
        known = get(name).param_names()
        unknown = sorted(set((params or {}).get(name) or {}) - set(known))
        if unknown:
            raise AnalysisError(
                f"params.{name}.{unknown[0]}", f"unknown hyper-parameter of {name}; known: {', '.join(known) or 'none'}"
            )


def train(
    progress: Progress,
    store: Store,
    dataset_id: int,
    classifiers: Sequence[str] = DEFAULT_CLASSIFIERS,
    *,
    mode: str = DEFAULT_MODE,
    seed: int = 0,
    cache: dict | None = None,
    params: dict | None = None,
    executor=None,
) -> dict:
    """Job: fit each classifier on the dataset's training half; store them. Fails with the classifier's
    own message (e.g. "segments: training needs both classes (got 0 intentional, …)").
    `cache` (dataset id → load_dataset result) avoids re-deriving segments within one process; `params`
    ({classifier: {hyper-parameter: value}}) overrides the classifiers' defaults; `executor` runs the
    independent parts of a `parallel_fit` classifier (backend/analysis/train_pool.py)."""
    check_params(classifiers, params)
    progress(0.0, "loading dataset")
    cache = {} if cache is None else cache
    if dataset_id not in cache:
        cache[dataset_id] = load_dataset(store, dataset_id, progress, (0.0, 0.2))
    info, train_segs, _ = cache[dataset_id]
    ids = []
    for i, name in enumerate(classifiers):
        progress(0.2 + 0.8 * i / len(classifiers), f"training {name} on {len(train_segs)} segments")
        try:
            model = create(name, **classifier_params(name, mode, seed, params))
        except (TypeError, ValueError) as exc:
            raise AnalysisError(f"params.{name}", str(exc)) from None
        model.set_dataset(dataset_id, info.get("seed"))
        fit: Callable[..., object] = model.fit  # a parallel_fit class's fit also takes executor= (models/hmm.py)
        if executor is not None and model.parallel_fit:
            fit(train_segs, executor=executor)
        else:
            fit(train_segs)
        model.metadata["dataset_kind"] = info["kind"]
        ids.append(save_fitted_model(store, model, int(dataset_id), name))
    progress(1.0, f"trained {', '.join(classifiers)}")
    return {"dataset_id": int(dataset_id), "model_ids": ids}


def model_info(row: FittedModel) -> dict:
    md = row.meta or {}  # the classifier's metadata (datasets_store.save_fitted_model)
    params = md.get("params", {})
    return {
        "id": row.id,
        "name": row.name,
        "dataset_id": row.dataset_id,
        "mode": params.get("mode"),
        "seed": params.get("seed"),
        "params": params,
        "n_train": md.get("n_train"),
        "dataset_kind": md.get("dataset_kind"),
        "versions": md.get("versions", {}),
        "created_at": row.created_at.isoformat() if row.created_at else None,
    }


def latest_models(store: Store, dataset_id: int) -> list[FittedModel]:
    """The newest fitted model of each classifier name for a dataset, in DEFAULT_CLASSIFIERS order."""
    with store.session() as s:
        rows = s.scalars(
            select(FittedModel).where(FittedModel.dataset_id == int(dataset_id)).order_by(FittedModel.id.desc())
        ).all()
    newest: dict[str, FittedModel] = {}
    for r in rows:
        newest.setdefault(r.name, r)
    order = {n: i for i, n in enumerate(DEFAULT_CLASSIFIERS)}
    return sorted(newest.values(), key=lambda r: (order.get(r.name, 99), r.name))
