"""The virtual adaptive cohort (models/adaptive_study.py): × real time per CPU second, and the worst tick of
the scorer + policy (models.replay AdaptiveAssist.scale + observe per servo step over whole adaptive trials
in the Python servo loop, the live one's; the study's adaptive trials run on the compiled engine).

Goals (issue 17 §4): a virtual adaptive cohort ≥ 40× real time per core; scorer + policy ≤ 200 µs p99.
× real time = simulated time of the trials / process CPU time (one process, one core): for the whole study
(training cohort, fixed block with its replay, adaptive block) and for the adaptive block's trials alone.

    .venv/bin/python bench/bench_adaptive.py [--subjects 4] [--train-subjects 2] [--tasks 0,10] [--model baseline]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.header import header  # noqa: E402
from device.adaptation import make_policy  # noqa: E402
from device.default_protocol import DEFAULT_PROTOCOL  # noqa: E402
from device.tasks import spec_kind  # noqa: E402
from device.virtual.cohort import simulate_trial  # noqa: E402
from device.virtual.params import draw_subjects, population  # noqa: E402
from models.adaptive_study import run_adaptive_study  # noqa: E402
from models.online import OnlineScorer  # noqa: E402
from models.replay import AdaptiveAssist  # noqa: E402


class TimedAssist(AdaptiveAssist):
    """AdaptiveAssist timing scale + observe of every step (perf_counter_ns; ~0.1 µs of it is the clock)."""

    def reset(self) -> None:
        super().reset()
        self.ticks: list[int] = []
        self._t0 = 0

    def scale(self, t, element, penetration):
        t0 = time.perf_counter_ns()
        s = super().scale(t, element, penetration)
        self._t0 = time.perf_counter_ns() - t0
        return s

    def observe(self, sample):
        t0 = time.perf_counter_ns()
        super().observe(sample)
        self.ticks.append(self._t0 + time.perf_counter_ns() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=4)
    ap.add_argument("--train-subjects", type=int, default=2)
    ap.add_argument("--tasks", default="0,10")
    ap.add_argument("--model", default="baseline")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    print(header())
    specs = [DEFAULT_PROTOCOL[int(i)] for i in a.tasks.split(",")]
    c0 = time.process_time()
    study = run_adaptive_study(a.subjects, specs, model_name=a.model, seed=a.seed, n_train=a.train_subjects)
    cpu = time.process_time() - c0
    sim = sum(tr.meta["duration"] for tr in study.trials)
    ad = [tr for tr in study.trials if tr.block == "adaptive"]
    ad_sim, ad_cpu = sum(tr.meta["duration"] for tr in ad), sum(tr.meta["cpu_time"] for tr in ad)
    print(f"study: {a.subjects} subjects × {len(specs)} tasks × 2 blocks (+ {a.train_subjects} training subjects), "
          f"model {a.model}: {sim:.1f} s simulated (study trials) in {cpu:.1f} s CPU → {sim / cpu:.1f}× real time "
          f"per CPU second (training and replays included)")  # fmt: skip
    print(f"adaptive block alone: {ad_sim:.1f} s simulated in {ad_cpu:.1f} s CPU → {ad_sim / ad_cpu:.1f}× real time "
          f"per CPU second (goal ≥ 40×)")  # fmt: skip
    ticks = []
    subj = draw_subjects(a.subjects, a.seed, population("novice"))
    for j, spec in enumerate(specs):  # one whole adaptive trial per task, subject 0, timed per step
        rec = study.recognisers[spec_kind(spec)]
        assist = TimedAssist(OnlineScorer(rec.model, rec.gamma, task_kind=spec_kind(spec)), make_policy("yield"))
        # the Python loop, as the live servo runs it (the compiled engine applies the policy in its kernel)
        simulate_trial(subj[0], spec, a.seed, j, engine="reference", assist=assist)
        ticks += assist.ticks
    us = np.asarray(ticks) / 1e3
    print(f"scorer + policy per step ({us.size} steps): median {np.median(us):.1f} µs, p99 {np.percentile(us, 99):.1f} µs, "
          f"max {us.max():.1f} µs (goal p99 ≤ 200 µs)")  # fmt: skip


if __name__ == "__main__":
    main()
