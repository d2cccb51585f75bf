"""Datasets from trial filters and classifier training, as background jobs (backend/jobs.py).

Trial selection: completed trials filtered by task kind, subject codes, source, cohorts, protocol and/or
explicit ids (a trial's protocol is its session's or its cohort's); trials whose input-quality record
carries a flag (trials.flagged) are left out unless the filter says `include_flagged` — the dataset records
that choice and the ids it left out.  A selection that spans several cohorts or protocols is refused
unless it asks to `mix` them (backend/analysis/dataset_check.py `mixing`).
Segments: backend.analysis.segments_store — a trial's stored segments are reused when they were labelled
with the same labeller settings; otherwise the trial is cut and labelled again and the new segments are
stored beside the old ones (never deleting segments an older dataset refers to).
Datasets: backend.analysis.datasets_store; this module adds to the row's `meta` the filters, trial ids,
sizes and labeller margin.  Training: each requested classifier (models.registry) is fitted on the training
half and stored through datasets_store.save_fitted_model.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from sqlalchemy import select

from backend.analysis import datasets_store
from backend.analysis.datasets_store import save_dataset, save_fitted_model
from backend.analysis.segments_store import load_segments, save_segments
from backend.db.engine import Store
from backend.db.models import TRIAL_SOURCES, Cohort, FittedModel, Subject, SubjectSession, Trial, TrialStatus
from backend.db.models import Dataset as DatasetRow
from backend.db.samples import read_trial
from models.datasets import make_dataset
from models.labels import LabelSettings, geometry_from_meta, label_segments
from models.net_modes import DEFAULT_MODE as NET_DEFAULT_MODE
from models.net_modes import MODES as NET_MODES
from models.registry import DEFAULT_CLASSIFIERS, create, get
from models.segments import segments_from_trial

TASK_KINDS = ("path", "target")
SOURCES = TRIAL_SOURCES
MODES = NET_MODES
DEFAULT_MODE = NET_DEFAULT_MODE
NET_CLASSIFIERS = ("stnn", "spnn")
BASELINE_CLASSIFIERS = ("baseline", "contact_time")

Progress = Callable[[float, str], None]


class AnalysisError(ValueError):
    """A request that cannot be served; `field` names the offending input."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason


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


def _noop(fraction: float, message: str = "") -> None:
    pass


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
    progress: Progress = _noop,
    span: tuple[float, float] = (0.0, 1.0),
) -> list:
    settings = label_settings(margin)
    out = []
    for i, tid in enumerate(trial_ids):
        out += trial_segments(store, tid, settings)
        progress(span[0] + (span[1] - span[0]) * (i + 1) / len(trial_ids), f"segments of trial {tid}")
    return out


def _sizes(segs) -> dict:
    return {"intentional": sum(s.label == 1 for s in segs), "unintentional": sum(s.label == -1 for s in segs)}


def build_datasets(
    progress: Progress,
    store: Store,
    filters: dict,
    method: str = "random",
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
        segs = segments_of_trials(store, ids, margin, progress, span)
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
            row = s.get(DatasetRow, did)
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
    store: Store, dataset_id: int, progress: Progress = _noop, span: tuple[float, float] = (0.0, 1.0)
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


def classifier_params(name: str, mode: str, seed: int, overrides: dict | None = None) -> dict:
    """Hyper-parameters of one classifier: the seed, the nets' training mode, then explicit overrides."""
    takes_seed = name not in BASELINE_CLASSIFIERS and "seed" in get(name).param_names()  # hmm_sprt: its HMMs'
    params = {"seed": int(seed)} if takes_seed else {}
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
        if executor is not None and model.parallel_fit:
            model.fit(train_segs, executor=executor)
        else:
            model.fit(train_segs)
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
