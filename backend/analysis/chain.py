"""The whole analysis chain in one process, for `aclab analyse` and bench/bench_chain.py: segments →
datasets → training (optionally in spawned processes) → evaluation → report (backend/analysis/reports.py)
and, with `headline`, the held-out protocol replicated over the store's cohorts
(backend/analysis/replication.py) into headline.json (backend/analysis/headline.py), with the wall time of
every stage."""

from __future__ import annotations

import os
import time
from pathlib import Path

from backend.analysis.chain_config import ChainConfig
from backend.analysis.datasets import build_datasets, load_dataset
from backend.analysis.evaluation_store import evaluate_models
from backend.analysis.headline import build_headline, git_revision, write_headline
from backend.analysis.progress import Progress, no_progress
from backend.analysis.replication import run_replication as _replicate
from backend.analysis.reports import build_report, create_report_row
from backend.analysis.train_pool import fit_pairs
from backend.analysis_error import AnalysisError
from backend.db.engine import Store


def _headline(progress, store: Store, specs: list, cohort_ids, settings: dict, filters: dict):
    """(replication, None), or (None, reason) when the store holds no virtual cohort and none was asked for."""
    try:
        return _replicate(progress, store, specs, cohort_ids=cohort_ids, filters=filters, **settings), None
    except AnalysisError as exc:
        if exc.field != "cohorts" or cohort_ids:
            raise
        return None, exc.reason  # a store without virtual cohorts: the report alone


def _span(progress: Progress, start: float, width: float) -> Progress:
    """`progress` of a stage that covers [start, start + width] of the chain."""

    def report(fraction: float, message: str = "") -> None:
        progress(start + width * fraction, message)

    return report


def _fit_and_evaluate(progress: Progress, store: Store, ids: list[int], config: ChainConfig, timings: dict):
    """Segments of each dataset loaded once (the cache), every classifier fitted on each, then evaluated."""
    cache: dict = {}
    t1 = time.perf_counter()
    for did in ids:  # derive the segments once per dataset for the later stages
        cache[did] = load_dataset(store, did)
    timings["reload segments"] = time.perf_counter() - t1
    t = time.perf_counter()
    done = fit_pairs(
        _span(progress, 0.15, 0.5),
        store,
        ids,
        config.classifiers,
        mode=config.mode,
        seed=config.seed,
        params=None if config.params is None else dict(config.params),
        cache=cache,
        workers=config.workers,
    )
    timings["training wall"] = time.perf_counter() - t
    model_ids: list[int] = []
    t_train: dict[str, float] = {}
    for _did, name, mids, seconds in done:
        model_ids += mids
        t_train[name] = t_train.get(name, 0.0) + seconds
    timings["training cpu-sum"] = sum(t_train.values())
    timings.update({f"training {k}": v for k, v in t_train.items()})
    t = time.perf_counter()
    evaluate_models(_span(progress, 0.65, 0.15), store, model_ids, cache=cache)
    timings["evaluation"] = time.perf_counter() - t
    return cache, model_ids


def _chain_headline(progress: Progress, store: Store, config: ChainConfig, timings: dict):
    """(replication, None) / (None, reason) with `config.headline`, else (None, None)."""
    if not config.headline:
        return None, None
    t = time.perf_counter()
    settings = dict(
        mode=config.mode, workers=config.workers, n_boot=config.n_boot, boot_seed=config.boot_seed, seed=config.seed
    )
    out = _headline(
        _span(progress, 0.8, 0.1),
        store,
        list(config.headline_specs or config.classifiers),
        None if config.cohort_ids is None else list(config.cohort_ids),
        settings,
        {k: v for k, v in config.filters.items() if k == "include_flagged"},
    )
    timings["headline"] = time.perf_counter() - t
    return out


def run_chain(store: Store, config: ChainConfig, *, data_dir: str, progress: Progress = no_progress) -> dict:
    """Whole chain on the store: segments → datasets → training → evaluation → report; wall time per stage.
    `config.workers` > 1 fits the (dataset, classifier) pairs with a pool of that many spawned processes
    (backend/analysis/train_pool.py).  `config.headline` also runs the held-out protocol over the store's
    cohorts (`config.cohort_ids`, default all; in `workers` processes) and writes headline.json beside the
    report (backend.analysis.headline)."""
    load_start = list(os.getloadavg())
    revision = git_revision()  # of the code loaded now (spawned workers read the tree: checked again at the end)
    t0 = time.perf_counter()
    built = build_datasets(_span(progress, 0.0, 0.15), store, dict(config.filters), config.method, seed=config.seed)
    timings: dict[str, float] = dict(built["timings"])
    ids = [d["id"] for d in built["datasets"]]
    cache, model_ids = _fit_and_evaluate(progress, store, ids, config, timings)
    rep, skipped = _chain_headline(progress, store, config, timings)
    t = time.perf_counter()
    rid = create_report_row(store, ids, config.title)
    summary = None if rep is None else {"cohorts": rep["cohorts"], "protocol": rep["protocol"]}
    files = build_report(
        _span(progress, 0.9, 0.1),
        store,
        data_dir,
        rid,
        dataset_ids=ids,
        title=config.title,
        cache=cache,
        out=config.out,
        n_boot=config.n_boot,
        boot_seed=config.boot_seed,
        headline=summary,
    )
    timings["report"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    if rep is not None:
        end = git_revision()
        head = build_headline(
            rep,
            command=config.command,
            load_start=load_start,
            timings=timings,
            revision=revision if end == revision else end,
        )
        files["headline"] = str(write_headline(Path(files["folder"]) / "headline.json", head))
    return {
        "datasets": built["datasets"],
        "model_ids": model_ids,
        "report_id": rid,
        "files": files,
        "timings": timings,
        "headline_skipped": skipped,
    }
