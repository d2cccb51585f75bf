"""Replication over cohorts: the held-out protocol of models.evaluation.heldout on every cohort of the store.

Each cohort is one replicate.  Within a cohort and task kind, the subjects are split (seeded): half train
every recogniser (on the automatic labels, as a lab with people would), the other half is held out and split
again into two groups that calibrate each other (`cross_calibrated`: Γ on one group, figures on the other,
and the reverse).  The held-out segments are scored once; the figures are evaluated against the virtual
subjects' recorded intent ("truth") and against the automatic labels ("labels"), each with the two-level
cluster bootstrap (cohorts, then subjects).  Fits run in `workers` spawned processes, one job per
(cohort, kind, recogniser); the bootstraps of the (kind, against) pairs too.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from sqlalchemy import select

from backend.analysis.progress import Progress
from backend.analysis.segmenting import segments_of_trials
from backend.analysis.selection import TrialFilter, select_trials
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from backend.db.models import Cohort as CohortRow
from backend.db.models import SweepPoint, Trial
from models.net_modes import DEFAULT_MODE

TRAIN_FRACTION = 0.5
PROTOCOL = (
    "by subject within each cohort and task: half the subjects train, the other half is held out and split in "
    "two groups that calibrate each other (Γ on one group, figures on the other, and the reverse), so every "
    "held-out subject is tested once at an operating point from other subjects"
)
_SEGMENTS: dict | None = None  # worker: {(cohort index, kind): segments}


def store_cohorts(store: Store, cohort_ids: Sequence[int] | None = None, filters: dict | None = None) -> list[dict]:
    """The virtual cohorts of the store (or those given), each with its completed trials of each kind.

    Parameters
    ----------
    store : Store
        The store.
    cohort_ids : sequence of int, optional
        Only these cohorts (default every cohort with trials that is not a sweep's point).
    filters : dict, optional
        TrialFilter fields applied on top (e.g. include_flagged).

    Returns
    -------
    list of dict
        {"cohort_id", "name", "seed", "preset", "subjects", "trials": {kind: [ids]}}, by cohort id.

    Raises
    ------
    AnalysisError
        For an unknown cohort id (field "cohorts").
    """
    with store.session() as s:
        rows = list(s.scalars(select(CohortRow).order_by(CohortRow.id)))
        known = {r.id for r in rows}
        if cohort_ids:
            missing = sorted(set(map(int, cohort_ids)) - known)
            if missing:
                raise AnalysisError("cohorts", f"no cohort {missing[0]} in the store")
            rows = [r for r in rows if r.id in set(map(int, cohort_ids))]
        else:  # a sweep's cohorts vary the task or the population: never mixed in silently
            swept = set(s.scalars(select(SweepPoint.cohort_id).where(SweepPoint.cohort_id.is_not(None))))
            rows = [r for r in rows if r.id not in swept]
        trials = {r.id: [int(t) for t in s.scalars(select(Trial.id).where(Trial.cohort_id == r.id))] for r in rows}
    out = []
    for r in rows:
        if not trials[r.id]:
            continue
        by_kind = select_trials(store, TrialFilter(**{**(filters or {}), "trial_ids": trials[r.id]}))
        p = r.params or {}
        out.append(
            {
                "cohort_id": r.id,
                "name": f"seed {p.get('seed')}",
                "seed": p.get("seed"),
                "preset": p.get("preset", "easy (population version 1)"),
                "subjects": p.get("n_subjects"),
                "trials": by_kind,
            }
        )
    return out


def split_subjects(subjects: Sequence[str], seed: int, train_fraction: float = TRAIN_FRACTION) -> tuple[list, list]:
    """(training subjects, held-out subjects): a seeded permutation of the sorted subjects, cut at the fraction.

    Parameters
    ----------
    subjects : sequence of str
        Subject codes (at least 3: one to train, two to calibrate each other).
    seed : int
        Seed of the permutation.
    train_fraction : float, optional
        Share of subjects that train; default 0.5.

    Returns
    -------
    tuple of (list, list)
    """
    subs = sorted(set(subjects))
    if len(subs) < 3:
        raise AnalysisError("subjects", f"held-out operating points need at least 3 subjects, got {len(subs)}")
    order = [subs[i] for i in np.random.default_rng(seed).permutation(len(subs))]
    k = min(max(1, round(train_fraction * len(subs))), len(subs) - 2)
    return sorted(order[:k]), sorted(order[k:])


def _load(store: Store, cohorts: list[dict]) -> dict:
    return {
        (i, kind): segments_of_trials(store, ids)
        for i, c in enumerate(cohorts)
        for kind, ids in sorted(c["trials"].items())
    }


def _init(store: Store, cohorts: list[dict]) -> None:
    global _SEGMENTS
    _SEGMENTS = _load(store, cohorts)
    for segs in _SEGMENTS.values():  # the recognisers read force (and penetration) only: free the rest
        for s in segs:
            s.tip = s.element = s.intent = None


def _fit_score(job: tuple) -> tuple:
    """Worker: fit one recogniser on a cohort's training subjects; score its held-out segments."""
    from models.evaluation.specs import make_classifier
    from models.evaluation.thesis import default_times, score_matrix

    i, kind, spec, seed, mode = job
    t = time.perf_counter()
    segs = _SEGMENTS[(i, kind)]  # type: ignore[index]
    train_subj, _ = split_subjects([s.subject for s in segs], seed)
    train = [s for s in segs if s.subject in set(train_subj)]
    held = [s for s in segs if s.subject not in set(train_subj)]
    model = make_classifier(spec, seed, mode).fit(train)
    scores = score_matrix(model, held, default_times())
    return i, kind, spec, scores, time.perf_counter() - t


def _bootstrap(job: tuple) -> tuple:
    from models.evaluation.heldout import evaluate_cohorts

    kind, against, cohorts, n_boot, boot_seed = job
    t = time.perf_counter()
    res = evaluate_cohorts(cohorts, n_boot=n_boot, seed=boot_seed).to_dict()
    return kind, against, res, time.perf_counter() - t


def _pools(segments: dict, cohorts: list[dict], scores: dict, specs: Sequence[str], seed: int) -> dict:
    """{(kind, against): [Cohort]} from the held-out segments and their scores."""
    from models.evaluation.heldout import AGAINST, ScoredPool, cross_calibrated, segment_arrays
    from models.evaluation.specs import spec_name
    from models.evaluation.thesis import default_times

    out: dict = {}
    for (i, kind), segs in sorted(segments.items()):
        train_subj, _ = split_subjects([s.subject for s in segs], seed)
        held = [s for s in segs if s.subject not in set(train_subj)]
        for against in AGAINST:
            if against == "truth" and any(s.truth not in (-1, 1) for s in held):
                continue  # not a virtual cohort (or intent not recorded): labels only
            arr = segment_arrays(held, against)
            pool = ScoredPool(
                [spec_name(sp) for sp in specs], [scores[(i, kind, sp)] for sp in specs], times=default_times(), **arr
            )
            out.setdefault((kind, against), []).append(cross_calibrated(cohorts[i]["name"], pool, seed))
    return out


def _fit_all(progress, store: Store, cohorts: list, segments: dict, specs: list, workers: int) -> list:
    """Every (cohort, kind, spec) fit and scoring, in `workers` spawned processes (or here)."""
    jobs = [(i, kind, sp, seed, mode) for (i, kind) in sorted(segments) for sp, seed, mode in specs]
    done = []
    if workers > 1:
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init, initargs=(store, cohorts)) as ex:
            for k, r in enumerate(ex.map(_fit_score, jobs)):
                done.append(r)
                progress(0.8 * (k + 1) / len(jobs), f"cohort {cohorts[r[0]]['name']} {r[1]}: {r[2]} fitted")
        return done
    global _SEGMENTS
    _SEGMENTS = segments
    for k, j in enumerate(jobs):
        done.append(_fit_score(j))
        progress(0.8 * (k + 1) / len(jobs), f"cohort {cohorts[j[0]]['name']} {j[1]}: {j[2]} fitted")
    return done


def _bootstrap_all(pools: dict, n_boot: int, boot_seed: int, workers: int) -> tuple[dict, dict]:
    """({kind: {against: result dict}}, {"kind against": seconds}) of every (kind, against) evaluation."""
    jobs = [(kind, against, cs, n_boot, boot_seed) for (kind, against), cs in sorted(pools.items())]
    if workers > 1:
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
            outs = list(ex.map(_bootstrap, jobs))
    else:
        outs = [_bootstrap(j) for j in jobs]
    results: dict = {}
    seconds = {}
    for kind, against, res, sec in outs:
        results.setdefault(kind, {})[against] = res
        seconds[f"{kind} {against}"] = sec
    return results, seconds


def run_replication(
    progress: Progress,
    store: Store,
    specs: Sequence[str],
    *,
    cohort_ids: Sequence[int] | None = None,
    mode: str = DEFAULT_MODE,
    workers: int = 2,
    n_boot: int = 1000,
    boot_seed: int = 0,
    seed: int = 0,
    filters: dict | None = None,
) -> dict:
    """The held-out protocol over the cohorts of the store (see the module docstring).

    Parameters
    ----------
    progress : callable
        progress(fraction, message).
    store : Store
        The store.
    specs : sequence of str
        Recogniser specs "name[:mode]" (models.evaluation.specs).
    cohort_ids : sequence of int, optional
        Cohorts to use (default every cohort with trials).
    mode : str, optional
        Net mode of specs without one.
    workers : int, optional
        Processes (1 = in this process).
    n_boot, boot_seed : int, optional
        Bootstrap draws and seed.
    seed : int, optional
        Seed of the subject splits and of the recognisers' initialisation.
    filters : dict, optional
        TrialFilter fields (e.g. include_flagged).

    Returns
    -------
    dict
        cohorts, protocol, results {kind: {against: HeldoutResult dict}}, labeller, timings, fits.
    """
    from models.labels import agreement

    t0 = time.perf_counter()
    cohorts = store_cohorts(store, cohort_ids, filters)
    if not cohorts:
        raise AnalysisError("cohorts", "the store holds no cohort with completed trials")
    segments = _load(store, cohorts)  # cut, label and store once, before the workers read them
    for segs in segments.values():
        split_subjects([s.subject for s in segs], seed)  # refuse too few subjects before any fit
    t1 = time.perf_counter()
    done = _fit_all(progress, store, cohorts, segments, [(sp, seed, mode) for sp in specs], workers)
    t2 = time.perf_counter()
    scores = {(i, kind, sp): sc for i, kind, sp, sc, _ in done}
    pools = _pools(segments, cohorts, scores, specs, seed)
    results, boot_seconds = _bootstrap_all(pools, n_boot, boot_seed, workers)
    progress(1.0, "bootstrap done")
    labeller = {
        kind: [agreement(segments[(i, kind)]) for i in range(len(cohorts)) if (i, kind) in segments]
        for kind in sorted({k for _, k in segments})
    }
    fits = [{"cohort": cohorts[i]["name"], "kind": kind, "spec": sp, "seconds": sec} for i, kind, sp, _, sec in done]
    return {
        "cohorts": [{k: c[k] for k in ("cohort_id", "name", "seed", "preset", "subjects")} for c in cohorts],
        "protocol": {
            "split": PROTOCOL,
            "train_fraction": TRAIN_FRACTION,
            "split_seed": seed,
            "init_seed": seed,
            "training_labels": "automatic (models.labels)",
            "specs": list(specs),
        },
        "results": results,
        "labeller": labeller,
        "fits": fits,
        "timings": {
            "headline segments": t1 - t0,
            "fits wall": t2 - t1,
            "fits cpu-sum": sum(f["seconds"] for f in fits),
            "bootstrap wall": time.perf_counter() - t2,
            **{f"bootstrap {k}": v for k, v in boot_seconds.items()},
        },
    }
