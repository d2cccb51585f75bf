"""Classifier benchmark: training time of each classifier on a virtual cohort's datasets (one per task
kind, random stratified halves), their validation AUC over time, and the online cost per servo sample
(incremental statistical features, StNN forward) and per 35 ms decision (two HMM forwards on 50 samples,
SpNN wavelet energy + forward), against the 1 kHz loop's 1000 µs budget.

    .venv/bin/python bench/bench_classifiers.py [--subjects 12] [--seed 0] [--cache /tmp/cohort.npz]

All figures in one run, side by side (e.g. the numba HMM forward next to hmmlearn's `score`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from models.datasets import make_dataset  # noqa: E402
from models.features import IncrementalStats, wavelet_energy  # noqa: E402
from models.labels import agreement, labelled_segments  # noqa: E402
from models.registry import create  # noqa: E402
from models.segments import Segment, penetration_peaks  # noqa: E402

TIMES = (0.1, 0.25, 0.5, 1.0, 2.0)
CONFIGS = [
    ("baseline", {}),
    ("hmm", {}),
    ("stnn", {"mode": "whole"}),
    ("stnn", {"mode": "prefixes"}),
    ("spnn", {"mode": "whole"}),
    ("spnn", {"mode": "prefixes"}),
]


def cohort_segments(n_subjects: int, seed: int, cache: Path | None) -> tuple[list[Segment], dict]:
    if cache and cache.exists():
        with np.load(cache, allow_pickle=False) as z:
            rows = json.loads(str(z["meta"]))
            segs = [Segment(**r, force=z[f"f{i}"], penetration=z[f"p{i}"]) for i, r in enumerate(rows["segs"])]
        return segs, rows["info"]
    from device.virtual.cohort import simulate_cohort

    t0 = time.perf_counter()
    segs: list[Segment] = []
    n_trials = n_samples = 0
    for i, (_, task, samples, meta) in enumerate(simulate_cohort(n_subjects, seed)):
        segs += labelled_segments(samples, {**meta, "trial_id": i}, task)
        n_trials += 1
        n_samples += len(samples)
    info = {
        "subjects": n_subjects,
        "trials": n_trials,
        "samples": n_samples,
        "simulate_and_segment_s": time.perf_counter() - t0,
        "agreement": {k: agreement([s for s in segs if s.task_kind == k]) for k in ("path", "target")},
    }
    if cache:
        keep = ("trial_id", "subject", "task_kind", "start", "end", "t_start", "t_end", "label", "truth")
        meta = {"segs": [{k: getattr(s, k) for k in keep} for s in segs], "info": info}
        arrays = {f"f{i}": s.force for i, s in enumerate(segs)} | {f"p{i}": s.penetration for i, s in enumerate(segs)}
        np.savez(cache, meta=np.array(json.dumps(meta)), **arrays)
    return segs, info


def per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def training_and_auc(segs: list[Segment]) -> dict:
    from sklearn.metrics import roc_auc_score

    out = {}
    for kind in ("path", "target"):
        ks = [s for s in segs if s.task_kind == kind]
        if len({s.label for s in ks}) < 2:
            print(f"  {kind}: only one class, skipped")
            continue
        train, val = make_dataset(ks, kind, seed=0).select(ks)
        y = np.array([s.label for s in val])
        app, atp = penetration_peaks(ks)
        print(
            f"\n{kind}: {len(ks)} segments ({sum(s.label == 1 for s in ks)} intentional), train {len(train)}"
            f" / validation {len(val)}; APP {app * 1e3:.2f} mm, ATP {atp:.2f} s"
        )
        print(f"  {'classifier':18s} {'fit s':>7s}  " + "  ".join(f"AUC@{t:g}s" for t in TIMES))
        for name, params in CONFIGS:
            t0 = time.perf_counter()
            clf = create(name, **params).fit(train)
            fit_s = time.perf_counter() - t0
            scores = np.array([clf.score_over_time(s, np.array(TIMES)) for s in val])
            aucs = [roc_auc_score(y, scores[:, j]) for j in range(len(TIMES))]
            label = name + (f"/{params['mode']}" if "mode" in params else "")
            print(f"  {label:18s} {fit_s:7.1f}  " + "  ".join(f"{a:8.3f}" for a in aucs))
            out[(kind, label)] = clf
    return out


def online_costs(models: dict, segs: list[Segment]) -> None:
    from models.hmm import forward_loglik

    pick = lambda name: next(m for (k, lab), m in models.items() if lab.startswith(name))  # noqa: E731
    hmm, stnn, spnn = pick("hmm"), pick("stnn"), pick("spnn")
    f = np.concatenate([s.force for s in segs])[:200_000]
    inc = IncrementalStats()
    it = iter(np.tile(f, 3).tolist())

    def stat_update():
        inc.update(next(it))
        inc.values()

    stat_us = per_call_us(stat_update, 100_000)
    x7 = np.array(inc.values())
    st_np_us = per_call_us(lambda: stnn.predict_one(x7), 20_000)
    st_torch_us = per_call_us(lambda: stnn.predict_features(x7), 5_000)

    buf = np.ascontiguousarray(f[1000:1050])
    pi, pu = hmm.arrays_["int"], hmm.arrays_["unint"]
    hmm_fast_us = per_call_us(lambda: (forward_loglik(buf, *pi), forward_loglik(buf, *pu)), 5_000)
    mi, mu = hmm.models_["int"], hmm.models_["unint"]
    b2 = buf.reshape(-1, 1)
    hmm_lib_us = per_call_us(lambda: (mi.score(b2), mu.score(b2)), 500)

    long_seg = max(segs, key=lambda s: s.n).force
    sp = {}
    for n in (1000, 4000):
        p = long_seg[:n] if len(long_seg) >= n else np.resize(long_seg, n)
        sp[n] = per_call_us(lambda: spnn.predict_one(wavelet_energy(p)), 2_000)

    print("\nonline cost (µs)                                   per call   per 1 ms tick")
    print(f"  statistical features, incremental update+values  {stat_us:8.2f}   {stat_us:8.2f}")
    print(f"  StNN forward, numpy (online path)                 {st_np_us:8.2f}   {st_np_us:8.2f}")
    print(f"  StNN forward, torch (batch path, 1 row)           {st_torch_us:8.2f}   {st_torch_us:8.2f}")
    print(f"  HMM decision, 2 numba forwards on 50 samples      {hmm_fast_us:8.2f}   {hmm_fast_us / 35:8.2f}")
    print(
        f"  HMM decision, 2 hmmlearn score() on 50 samples    {hmm_lib_us:8.2f}   {hmm_lib_us / 35:8.2f}"
        f"   (numba ×{hmm_lib_us / hmm_fast_us:.0f} faster)"
    )
    for n, us in sp.items():
        print(f"  SpNN decision, wavelet + forward, {n:4d}-sample prefix {us:8.2f}   {us / 35:8.2f}")
    worst = stat_us + st_np_us + hmm_fast_us + sp[4000]
    print(f"  worst tick (all three + a decision of each, 4 s prefix): {worst:.1f} µs of 1000 µs")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", type=Path, default=None, help="npz of the cohort's segments (reused if present)")
    args = ap.parse_args(argv)
    segs, info = cohort_segments(args.subjects, args.seed, args.cache)
    print(
        f"cohort: {info['subjects']} subjects, {info['trials']} trials, {info['samples']} samples, "
        f"simulated + segmented in {info['simulate_and_segment_s']:.0f} s"
    )
    for k, a in info["agreement"].items():
        print(
            f"  labeller vs truth, {k}: n {a['n']}, accuracy {a['accuracy']:.3f}, κ {a['kappa']:.3f}, "
            f"confusion {a['confusion']}"
        )
    models = training_and_auc(segs)
    online_costs(models, segs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
