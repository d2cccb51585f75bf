"""The headline's bootstrap: the held-out figures of one task kind over C cohorts with the two-level cluster
bootstrap (cohorts, then subjects within each calibration/test group), B = 1000 (goal ≤ 60 s of CPU: the
headline runs four such evaluations, two at a time, so its bootstrap takes about twice that on 2 idle cores).

Each cohort is shaped like a default novice cohort's held-out half of one task kind (6 subjects, 2 groups of 3
that calibrate each other, ~210 + ~210 segments, the 119-time grid) with synthetic scores for seven
recognisers; it times models.evaluation.heldout.evaluate_cohorts (every figure, every paired difference, the
per-cohort intervals).  The headline runs four such evaluations (2 task kinds × truth/labels), two at a time.

    .venv/bin/python bench/bench_bootstrap.py [--B 1000] [--cohorts 5] [--classifiers 7]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench.header import header  # noqa: E402

GOAL_CPU_S = 60.0
NAMES = ["HMM", "StNN (whole)", "StNN (prefixes)", "SpNN (whole)", "SpNN (prefixes)", "baseline", "contact time"]


def cohort(rng, names, times, name):
    from models.evaluation.heldout import Cohort, ScoredPool

    n = 420
    labels = np.where(rng.random(n) < 0.5, 1, -1)
    lengths = np.where(labels == 1, rng.integers(30, 4000, n), rng.integers(30, 1500, n))
    subjects = np.array([f"S{k}" for k in rng.integers(0, 6, n)])
    scores = [
        rng.normal(size=(n, len(times))) + (k + 1) * 0.3 * times * (labels[:, None] == 1) for k in range(len(names))
    ]
    peak = rng.uniform(0, 1, n) * lengths / 1000
    pool = ScoredPool(names, scores, labels, lengths, peak, subjects, times)
    return Cohort(name, pool, [["S0", "S1", "S2"], ["S3", "S4", "S5"]], [(0, 1), (1, 0)])


def main() -> int:
    from models.evaluation import default_times
    from models.evaluation.heldout import evaluate_cohorts

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--B", type=int, default=1000)
    ap.add_argument("--cohorts", type=int, default=5)
    ap.add_argument("--classifiers", type=int, default=7)
    args = ap.parse_args()
    print(header())
    rng = np.random.default_rng(0)
    times = default_times()
    names = NAMES[: args.classifiers]
    cohorts = [cohort(rng, names, times, f"c{i}") for i in range(args.cohorts)]
    t0, c0 = time.perf_counter(), time.process_time()
    res = evaluate_cohorts(cohorts, n_boot=args.B, seed=0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = sum(len(c.pool.labels) for c in cohorts)
    print(
        f"two-level cluster bootstrap: B = {args.B}, {len(names)} classifiers, {args.cohorts} cohorts, {n} segments, "
        f"{len(times)} times, {len(res.keys)} figures with intervals"
    )
    print(
        f"  wall {wall:.1f} s, CPU {cpu:.1f} s (goal ≤ {GOAL_CPU_S:g} s CPU: {'met' if cpu <= GOAL_CPU_S else 'NOT met'}); "
        f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
