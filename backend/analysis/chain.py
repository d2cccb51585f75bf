"""The whole analysis chain in one process, for `aclab analyse` and bench/bench_chain.py: segments →
datasets → training (optionally in spawned processes) → evaluation → repeats with intervals → report
(backend/analysis/reports.py) and headline.json (backend/analysis/headline.py), with the wall time of
every stage."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from backend.analysis.evaluation_store import evaluate_models
from backend.analysis.headline import write_headline
from backend.analysis.repeats import run_repeats
from backend.analysis.reports import build_report, create_report_row
from backend.analysis.train_pool import fit_pairs
from backend.analysis.training import (
    DEFAULT_CLASSIFIERS,
    DEFAULT_MODE,
    Progress,
    build_datasets,
    load_dataset,
)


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
    repeats: int = 0,
    methods: Sequence[str] = ("random", "subject"),
    n_boot: int = 1000,
    boot_seed: int = 0,
    repeat_specs: Sequence[str] | None = None,
    command: str = "",
    cohort: dict | None = None,
) -> dict:
    """Whole chain on the store: segments → datasets → training → evaluation → report; wall time per stage.
    `workers` > 1 fits the (dataset, classifier) pairs with a pool of that many spawned processes
    (backend/analysis/train_pool.py).  `repeats` > 0 also
    repeats split + training + evaluation with seeds 0..repeats−1 for each of `methods` (in `workers`
    processes) and writes headline.json beside the report (backend.analysis.headline)."""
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
    rep = None
    if repeats > 0:
        t = time.perf_counter()
        rep = run_repeats(
            lambda f, m="": progress(0.8 + 0.1 * f, m),
            database_url,
            repeats,
            methods,
            list(repeat_specs or classifiers),
            mode,
            workers,
            filters,
            n_boot,
            boot_seed,
        )
        timings["repeats"] = time.perf_counter() - t
    t = time.perf_counter()
    rid = create_report_row(database_url, ids, title)
    summary = None if rep is None else {"R": repeats, "methods": list(methods), "runs": rep["runs"]}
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
        summary,
    )
    timings["report"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    if rep is not None:
        files["headline"] = str(
            write_headline(
                Path(files["folder"]) / "headline.json",
                rep,
                cache,
                ids,
                seed=seed,
                mode=mode,
                repeats=repeats,
                methods=methods,
                n_boot=n_boot,
                boot_seed=boot_seed,
                command=command,
                cohort=cohort,
                timings=timings,
            )
        )
    return {"datasets": built["datasets"], "model_ids": model_ids, "report_id": rid, "files": files, "timings": timings}
