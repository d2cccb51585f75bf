"""Fitting several (dataset, classifier) pairs at once on `workers` processes (issue 31: the default
cohort's training ≤ 30 s wall on 2 cores).

A classifier whose fit runs its independent parts on an executor (`parallel_fit`: the HMM's EM restarts of
both classes, models/hmm_em.py) is fitted in a thread of this process that hands those tasks to one spawned
process pool; the other classifiers (the nets, the baselines) are fitted meanwhile in this thread on the
segments already loaded here.  So the pool's processes load neither torch nor a dataset, and both cores work
from the start.  The pool's processes run at nice +10: on idle cores at full speed, under contention after
the web server, the servo loop and the job's own process.  Every fit is the serial fit — the same tasks on
the same inputs — so the fitted models are identical (tests/unit/test_train_pool.py);
bench/bench_training.py times both ways side by side.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor

from backend.analysis.datasets import load_dataset
from backend.analysis.progress import Progress, no_progress
from backend.analysis.training import check_params, train
from backend.db.engine import Store
from models.net_modes import DEFAULT_MODE
from models.registry import DEFAULT_CLASSIFIERS, get, preload

TRAIN_WORKERS = min(2, os.cpu_count() or 1)  # processes of a training job's pool (the lab machine: 2 cores)
POOL_NICE = 10  # the pool's processes yield to the server, the servo loop and the job's own process
Fitted = tuple[int, str, list[int], float]  # (dataset id, classifier, model ids, seconds)


def _fit(store: Store, did: int, name: str, cache: dict, executor=None, **kw) -> Fitted:
    t = time.perf_counter()
    out = train(no_progress, store, did, [name], cache=cache, executor=executor, **kw)
    return did, name, out["model_ids"], time.perf_counter() - t


def fit_pairs(
    progress: Progress,
    store: Store,
    dataset_ids: Sequence[int],
    classifiers: Sequence[str] = DEFAULT_CLASSIFIERS,
    *,
    mode: str = DEFAULT_MODE,
    seed: int = 0,
    params: dict | None = None,
    cache: dict | None = None,
    workers: int = TRAIN_WORKERS,
) -> list[Fitted]:
    """Fit every classifier on every dataset; `workers` > 1 runs the parallel fits' tasks in that many
    spawned processes (see the module docstring).  Returns (dataset id, classifier, model ids, seconds) in
    (dataset, classifier) order; `cache` (dataset id → load_dataset result) is filled on the way."""
    check_params(classifiers, params)
    cache = {} if cache is None else cache
    kw = {"mode": mode, "seed": seed, "params": params}
    pairs = [(did, name) for did in dataset_ids for name in classifiers]
    done: dict[tuple[int, str], Fitted] = {}

    def record(f: Fitted) -> None:
        done[f[:2]] = f
        progress(len(done) / len(pairs), f"trained {f[1]} on dataset {f[0]}")

    in_pool = [name for name in classifiers if get(name).parallel_fit]
    if workers <= 1 or not in_pool:  # no task for a pool
        for did, name in pairs:
            record(_fit(store, did, name, cache, **kw))
        return [done[p] for p in pairs]
    with ProcessPoolExecutor(
        workers, mp_context=mp.get_context("spawn"), initializer=os.nice, initargs=(POOL_NICE,)
    ) as pool:
        for _ in range(workers):  # the processes import while this one loads the datasets
            pool.submit(preload, in_pool)
        for did in dataset_ids:  # loaded once, here, before any thread reads the cache
            if did not in cache:
                cache[did] = load_dataset(store, did)
        parallel = [p for p in pairs if p[1] in in_pool]
        with ThreadPoolExecutor(max(1, len(parallel)), thread_name_prefix="aclab-fit") as threads:
            futures: list[Future] = [
                threads.submit(_fit, store, did, name, cache, pool, **kw) for did, name in parallel
            ]
            for did, name in pairs:
                if (did, name) not in parallel:
                    record(_fit(store, did, name, cache, **kw))
            for fut in futures:
                record(fut.result())
    return [done[p] for p in pairs]


def train_job(
    progress: Progress,
    store: Store,
    dataset_id: int,
    classifiers: Sequence[str] = DEFAULT_CLASSIFIERS,
    *,
    mode: str = DEFAULT_MODE,
    seed: int = 0,
    params: dict | None = None,
    workers: int = TRAIN_WORKERS,
) -> dict:
    """Job (POST /api/training): training.train's fits of one dataset, run as `fit_pairs` does."""
    progress(0.0, f"training {', '.join(classifiers)}")
    fitted = fit_pairs(
        progress, store, [int(dataset_id)], classifiers, mode=mode, seed=seed, params=params, workers=workers
    )
    return {"dataset_id": int(dataset_id), "model_ids": [i for f in fitted for i in f[2]]}
