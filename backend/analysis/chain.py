"""The whole analysis chain in one process, for `aclab analyse` and bench/bench_chain.py: segments →
datasets → training (optionally in spawned processes) → evaluation → report (backend/analysis/reports.py)
and, with `headline`, the held-out protocol replicated over the store's cohorts
(backend/analysis/replication.py) into headline.json (backend/analysis/headline.py), with the wall time of
every stage."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

from backend.analysis.evaluation_store import evaluate_models
from backend.analysis.headline import build_headline, git_revision, write_headline
from backend.analysis.replication import run_replication as _replicate
from backend.analysis.reports import build_report, create_report_row
from backend.analysis.train_pool import fit_pairs
from backend.analysis.training import (
    DEFAULT_CLASSIFIERS,
    DEFAULT_MODE,
    AnalysisError,
    Progress,
    build_datasets,
    load_dataset,
)


def _headline(progress, database_url: str, specs: list, cohort_ids, settings: dict, filters: dict):
    """(replication, None), or (None, reason) when the store holds no virtual cohort and none was asked for."""
    try:
        return _replicate(progress, database_url, specs, cohort_ids=cohort_ids, filters=filters, **settings), None
    except AnalysisError as exc:
        if exc.field != "cohorts" or cohort_ids:
            raise
        return None, exc.reason  # a store without virtual cohorts: the report alone


def run_chain(
    progress: Progress,
    database_url: str,
    data_dir: str,
    seed: int = 0,
    mode: str = DEFAULT_MODE,
    method: str = "random",
    classifiers: Sequence[str] = DEFAULT_CLASSIFIERS,
    filters: dict | None = None,
    title: str = "aclab study",
    params: dict | None = None,
    out: str | None = None,
    workers: int = 1,
    headline: bool = False,
    cohort_ids: Sequence[int] | None = None,
    n_boot: int = 1000,
    boot_seed: int = 0,
    headline_specs: Sequence[str] | None = None,
    command: str = "",
) -> dict:
    """Whole chain on the store: segments → datasets → training → evaluation → report; wall time per stage.
    `workers` > 1 fits the (dataset, classifier) pairs with a pool of that many spawned processes
    (backend/analysis/train_pool.py).  `headline` also runs the held-out protocol over the store's cohorts
    (`cohort_ids`, default all; in `workers` processes) and writes headline.json beside the report
    (backend.analysis.headline)."""
    load_start = list(os.getloadavg())
    revision = git_revision()  # of the code loaded now (spawned workers read the tree: checked again at the end)
    timings: dict[str, float] = {}
    cache: dict = {}
    t0 = time.perf_counter()
    built = build_datasets(lambda f, m="": progress(0.15 * f, m), database_url, filters or {}, method, seed)
    timings.update(built["timings"])
    ids = [d["id"] for d in built["datasets"]]
    t1 = time.perf_counter()
    for did in ids:  # derive the segments once per dataset for the later stages
        cache[did] = load_dataset(database_url, did)
    timings["reload segments"] = time.perf_counter() - t1
    t = time.perf_counter()
    done = fit_pairs(
        lambda f, m="": progress(0.15 + 0.5 * f, m),
        database_url,
        ids,
        classifiers,
        mode=mode,
        seed=seed,
        params=params,
        cache=cache,
        workers=workers,
    )
    timings["training wall"] = time.perf_counter() - t
    model_ids, t_train = [], {}
    for _did, name, mids, seconds in done:
        model_ids += mids
        t_train[name] = t_train.get(name, 0.0) + seconds
    timings["training cpu-sum"] = sum(t_train.values())
    timings.update({f"training {k}": v for k, v in t_train.items()})
    t = time.perf_counter()
    evaluate_models(lambda f, m="": progress(0.65 + 0.15 * f, m), database_url, model_ids, cache=cache)
    timings["evaluation"] = time.perf_counter() - t
    rep, skipped = None, None
    if headline:
        t = time.perf_counter()
        rep, skipped = _headline(
            lambda f, m="": progress(0.8 + 0.1 * f, m),
            database_url,
            list(headline_specs or classifiers),
            cohort_ids,
            dict(mode=mode, workers=workers, n_boot=n_boot, boot_seed=boot_seed, seed=seed),
            {k: v for k, v in (filters or {}).items() if k == "include_flagged"},
        )
        timings["headline"] = time.perf_counter() - t
    t = time.perf_counter()
    rid = create_report_row(database_url, ids, title)
    summary = None if rep is None else {"cohorts": rep["cohorts"], "protocol": rep["protocol"]}
    files = build_report(
        lambda f, m="": progress(0.9 + 0.1 * f, m),
        database_url,
        data_dir,
        rid,
        ids,
        title,
        cache,
        out,
        n_boot,
        boot_seed,
        headline=summary,
    )
    timings["report"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    if rep is not None:
        end = git_revision()
        head = build_headline(
            rep, command=command, load_start=load_start, timings=timings, revision=revision if end == revision else end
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
