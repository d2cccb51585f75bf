"""Issue 27's bench: training time of every recogniser on the default 12-subject cohort, and the per-step cost
of the live scorer + policy with each (models.replay AdaptiveAssist.scale + observe in the Python servo loop,
the live one's, as bench/bench_adaptive.py times it).

Training: the default cohort (`aclab simulate`: 12 novice subjects, seed 1, the default protocol), cut and
labelled automatically; each recogniser fitted on all segments of a task kind, in this process (one core),
process CPU time and wall time — goal ≤ 60 s each on 2 cores.  Per step: for each streaming recogniser and
the old ones beside it, fitted on the training half (by subject), Γ at Sp 0.9 on the other half, one whole
path trial (task 5) and one target trial (task 10) of a fresh subject under the yield policy — goal p99 ≤ 50 µs.

    .venv/bin/python bench/bench_recognisers.py [--subjects 12] [--seed 1] > bench/results/recognisers.txt
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.bench_adaptive import TimedAssist  # noqa: E402
from bench.header import header  # noqa: E402

TRAIN = ("baseline", "contact_time", "hmm", "hmm_sprt", "stnn", "spnn", "pboost:force", "pboost:device", "teaser")
LIVE = ("baseline", "hmm", "hmm_sprt", "stnn", "pboost:force", "pboost:device")
GOAL_FIT_S, GOAL_STEP_US = 60.0, 50.0


def cohort(n: int, seed: int) -> dict[str, list]:
    from concurrent.futures import ProcessPoolExecutor

    from device.virtual.cohort import simulate_cohort
    from models.labels import labelled_segments

    by_kind: dict[str, list] = {"path": [], "target": []}
    with ProcessPoolExecutor(2) as ex:
        for i, (_, task, samples, meta) in enumerate(simulate_cohort(n, seed, executor=ex)):
            by_kind[meta["task_kind"]] += labelled_segments(samples, {**meta, "trial_id": i}, task)
    return by_kind


def fit_times(by_kind: dict[str, list]) -> list[str]:
    from models.evaluation.specs import make_classifier

    lines = []
    for kind, segs in by_kind.items():
        for spec in TRAIN:
            model = make_classifier(spec, 0)
            c0, w0 = time.process_time(), time.perf_counter()
            model.fit(segs)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            extra = f", {model.metadata['n_series']} series" if "n_series" in model.metadata else ""
            lines.append(
                f"  fit {spec:14s} {kind:6s} {len(segs)} segments{extra}: {cpu:6.1f} s CPU, {wall:6.1f} s wall "
                f"(goal ≤ {GOAL_FIT_S:.0f} s) {'ok' if wall <= GOAL_FIT_S else 'OVER'}"
            )
            print(lines[-1], file=sys.stderr, flush=True)
    return lines


def step_costs(by_kind: dict[str, list], seed: int) -> list[str]:
    from device.adaptation import make_policy
    from device.default_protocol import DEFAULT_PROTOCOL
    from device.virtual.cohort import simulate_trial
    from device.virtual.params import draw_subjects, population
    from models.datasets import split_by_subject
    from models.evaluation.specs import make_classifier
    from models.online import OnlineScorer, trigger_gamma

    subj = draw_subjects(1, seed + 1000, population("novice"))[0]  # a subject of another cohort
    lines = []
    for spec in LIVE:
        ticks = []
        for j, task in ((5, DEFAULT_PROTOCOL[5]), (10, DEFAULT_PROTOCOL[10])):
            kind = "path" if j == 5 else "target"
            segs = [s for s in by_kind[kind]]
            for s in segs:
                s.label = int(s.truth) if s.truth in (-1, 1) else s.label
            train, val = split_by_subject(segs, kind, seed=0).select(segs)
            model = make_classifier(spec, 0).fit(train)
            gamma = trigger_gamma(model, val, 0.9)
            assist = TimedAssist(OnlineScorer(model, gamma, task_kind=kind), make_policy("yield"))
            simulate_trial(subj, task, seed + 1000, j, engine="reference", assist=assist)
            ticks += assist.ticks
        us = np.asarray(ticks) / 1e3
        p99 = np.percentile(us, 99)
        lines.append(
            f"  step {spec:14s} scorer + policy ({us.size} steps): median {np.median(us):.1f} µs, p99 {p99:.1f} µs, "
            f"max {us.max():.1f} µs (goal p99 ≤ {GOAL_STEP_US:.0f} µs) {'ok' if p99 <= GOAL_STEP_US else 'OVER'}"
        )
        print(lines[-1], file=sys.stderr, flush=True)
    return lines


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    print(header())
    t0 = time.perf_counter()
    by_kind = cohort(a.subjects, a.seed)
    print(f"cohort: {a.subjects} novice subjects, seed {a.seed}, default protocol: "
          f"{len(by_kind['path'])} path + {len(by_kind['target'])} target segments in {time.perf_counter() - t0:.0f} s")  # fmt: skip
    print("training time, each recogniser on all segments of a kind, one process:")
    print("\n".join(fit_times(by_kind)))
    print("live per-step cost (Python servo loop, yield policy, Γ at Sp 0.9):")
    print("\n".join(step_costs(by_kind, a.seed)))
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"  machine: {os.cpu_count()} cores, load average at the end {load}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
