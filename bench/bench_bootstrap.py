"""Cluster bootstrap over subjects, B = 1000, for all classifiers of one evaluation (goal ≤ 20 s).

A validation set shaped like the default cohort's path-following one (204 + 214 segments of 12 subjects,
the 119-time grid, five classifiers: HMM, StNN, SpNN and the two baselines), with synthetic scores; it
times models.evaluation.bootstrap.bootstrap_set (every figure and every paired difference at once).

    .venv/bin/python bench/bench_bootstrap.py [--B 1000] [--classifiers 5]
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


def main() -> int:
    from models.evaluation import default_times
    from models.evaluation.bootstrap import EvaluationSet, bootstrap_set

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--B", type=int, default=1000)
    ap.add_argument("--classifiers", type=int, default=5)
    args = ap.parse_args()
    print(header())
    rng = np.random.default_rng(0)
    times = default_times()
    labels = np.r_[np.ones(204, int), -np.ones(214, int)]
    lengths = np.where(labels == 1, rng.integers(500, 4000, len(labels)), rng.integers(60, 600, len(labels)))
    subjects = rng.integers(0, 12, len(labels))
    names = ["HMM", "StNN", "SpNN", "baseline", "contact time", "StNN (prefixes)", "SpNN (prefixes)"][
        : args.classifiers
    ]
    scores = [
        rng.normal(size=(len(labels), len(times))) + (k + 1) * 0.5 * times * (labels[:, None] == 1)
        for k in range(len(names))
    ]
    pen = np.zeros((len(labels), len(times)))
    es = EvaluationSet(names, scores, labels, lengths, pen, subjects, times)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = bootstrap_set(es, args.B, seed=0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"cluster bootstrap: B = {args.B}, {len(names)} classifiers, {len(labels)} segments, {len(times)} times, "
        f"{len(rows)} figures with intervals"
    )
    print(
        f"  wall {wall:.1f} s, CPU {cpu:.1f} s (goal ≤ 20 s: {'met' if wall <= 20 else 'NOT met'}); "
        f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
