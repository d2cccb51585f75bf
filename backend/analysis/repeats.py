"""Repeated split + training + evaluation on the store's segments, in parallel processes, and headline.json.

The segments of the selected trials are cut and labelled once (stored; backend.analysis.training), every
worker process reads them back once, then runs models.evaluation.repeats.run_repeat for its (kind, method,
seed) jobs.  The first repeat of each method also carries the cluster bootstrap over subjects of its split.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

from backend.analysis.training import DEFAULT_MODE, Progress, TrialFilter, segments_of_trials, select_trials

_SEGMENTS: dict | None = None


def load_segments(database_url: str, filters: dict | None = None) -> dict[str, list]:
    """{kind: labelled segments} of the completed trials matching `filters`."""
    by_kind = select_trials(database_url, TrialFilter(**(filters or {})))
    return {kind: segments_of_trials(database_url, ids) for kind, ids in sorted(by_kind.items())}


def _init(database_url: str, filters: dict | None) -> None:
    global _SEGMENTS
    _SEGMENTS = load_segments(database_url, filters)


def _job(job: tuple) -> dict:
    from models.evaluation.repeats import run_repeat

    kind, method, seed, specs, mode, n_boot, boot_seed = job
    t = time.perf_counter()
    out = run_repeat(_SEGMENTS[kind], kind, method, seed, specs, mode, n_boot=n_boot, boot_seed=boot_seed)
    out["seconds"] = time.perf_counter() - t
    return out


def clean(x):
    """JSON-safe copy: NaN and ±inf become None."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    return x


def run_repeats(
    progress: Progress,
    database_url: str,
    repeats: int = 5,
    methods: Sequence[str] = ("random", "subject"),
    specs: Sequence[str] = ("hmm", "stnn", "spnn", "baseline", "contact_time"),
    mode: str = DEFAULT_MODE,
    workers: int = 2,
    filters: dict | None = None,
    n_boot: int = 1000,
    boot_seed: int = 0,
) -> dict:
    """All repeats of every (kind, method); returns {"by": {kind: {method: aggregate}}, "runs": [...], timings}.
    For loso the repeats are the subjects (one fold each; `repeats` is ignored)."""
    from models.evaluation.repeats import aggregate

    t0 = time.perf_counter()
    segs = load_segments(database_url, filters)  # cut/label/store once, before the workers read them
    if not segs:
        raise ValueError("filters: no completed trials match the filters")
    jobs = []
    for kind in segs:
        n_subj = len({s.subject for s in segs[kind]})
        for method in methods:
            seeds = range(n_subj) if method == "loso" else range(repeats)
            jobs += [(kind, method, r, list(specs), mode, n_boot if r == 0 else 0, boot_seed) for r in seeds]
    t1 = time.perf_counter()
    results = []
    if workers > 1:
        with ProcessPoolExecutor(
            workers, mp_context=mp.get_context("spawn"), initializer=_init, initargs=(database_url, filters)
        ) as ex:
            for k, r in enumerate(ex.map(_job, jobs)):
                results.append(r)
                progress((k + 1) / len(jobs), f"repeat {r['kind']} {r['method']} seed {r['seed']}")
    else:
        global _SEGMENTS
        _SEGMENTS = segs
        for k, j in enumerate(jobs):
            results.append(_job(j))
            progress((k + 1) / len(jobs), f"repeat {j[0]} {j[1]} seed {j[2]}")
    by: dict = {}
    for kind in segs:
        for method in methods:
            rs = [r for r in results if r["kind"] == kind and r["method"] == method]
            agg = aggregate(rs)
            boot = next((r["bootstrap"] for r in rs if "bootstrap" in r), None)
            agg.update(
                {
                    "bootstrap": boot,
                    "sizes": [
                        {
                            "seed": r["seed"],
                            "n_train": r.get("n_train"),
                            "n_pos": r.get("n_pos"),
                            "n_neg": r.get("n_neg"),
                        }
                        for r in rs
                    ],
                }
            )
            by.setdefault(kind, {})[method] = agg
    runs = [{k: r.get(k) for k in ("kind", "method", "seed", "init_seed", "seconds", "skipped")} for r in results]
    return {
        "by": clean(by),
        "runs": runs,
        "timings": {
            "segments": t1 - t0,
            "repeats wall": time.perf_counter() - t1,
            "repeats cpu-sum": sum(r["seconds"] for r in results),
        },
    }
