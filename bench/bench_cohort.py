"""Bench: the default virtual cohort (12 subjects × 20 trials of the default protocol) through the product's
path (backend/cohorts.py run_cohort into a fresh SQLite file), and where the time goes.

Prints: wall time with N workers (goal ≤ 20 s on an idle 2-core machine), simulated seconds, × real time
overall and per core, the workers' CPU time per servo step, the time the parent spends storing (the workers
encode the chunks, the parent inserts them, one transaction per subject), and — on the reference Python loop —
the per-trial split of the servo step vs the virtual subject's hand model (timed by wrapping HandInput.hand).

    .venv/bin/python bench/bench_cohort.py [--subjects 12] [--workers 2] [--seed 1] [--preset novice]
                                           [--profile-only]   (only the per-preset hand-model profile)

The profile is printed for every preset side by side (easy = the first subject model, novice, expert).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.header import header  # noqa: E402
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_PROTOCOL, DEFAULT_TARGET_TASKS  # noqa: E402
from device.virtual import cohort as cohort_mod  # noqa: E402
from device.virtual.cohort import simulate_trial  # noqa: E402
from device.virtual.params import PRESETS, draw_subjects  # noqa: E402


class TimedHand:
    """Wraps a HandInput and accumulates the time spent in hand()."""

    def __init__(self, inner):
        self.inner, self.seconds, self.calls = inner, 0.0, 0
        self._clock = time.perf_counter

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def hand(self, t, state):
        c = self._clock
        t0 = c()
        out = self.inner.hand(t, state)
        self.seconds += c() - t0
        self.calls += 1
        return out


def hand_share(spec, task_index: int, preset: str = "novice") -> tuple[float, float, int]:
    """(loop seconds, hand seconds, steps) of one trial on the reference Python loop with the hand timed
    (the compiled step has no per-sample hand call to time)."""
    subject = draw_subjects(1, 1, PRESETS[preset])[0]
    timed: list[TimedHand] = []
    original = cohort_mod.ServoLoop

    def loop_with_timed_hand(device, constraint, recorder, hand, ws, flow=None, assist=None):
        th = TimedHand(hand)
        timed.append(th)
        return original(device, constraint, recorder, th, ws, flow=flow, assist=assist)

    cohort_mod.ServoLoop = loop_with_timed_hand
    try:
        samples, meta = simulate_trial(subject, spec, 1, task_index, engine="reference")
    finally:
        cohort_mod.ServoLoop = original
    return meta["wall_time"], timed[0].seconds, len(samples)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--preset", default="novice", choices=list(PRESETS))
    ap.add_argument("--profile-only", action="store_true")
    args = ap.parse_args()
    print(header())
    print(f"preset {args.preset}; load: {os.getloadavg()[0]:.2f} (1-min average) on {os.cpu_count()} cores")
    if not args.profile_only:
        run_cohort_bench(args)
    for kind, spec, j in (("path", DEFAULT_PATH_TASKS[0], 0), ("target", DEFAULT_TARGET_TASKS[0], 10)):
        for preset in PRESETS:
            loop_s, hand_s, n = hand_share(spec, j, preset)
            print(
                f"profile {kind:6} trial, {preset:6} (reference Python loop): {loop_s / n * 1e6:6.1f} µs/step total, hand model "
                f"{hand_s / n * 1e6:5.2f} µs/step ({hand_s / loop_s:5.1%}), servo step (device, FOAW, closest "
                f"point, force, recorder) {(loop_s - hand_s) / n * 1e6:6.1f} µs/step"
            )


def run_cohort_bench(args) -> None:
    """The product's path: backend/cohorts.py run_cohort into a fresh SQLite file (the workers simulate and
    encode, the parent inserts one transaction per subject), its store calls timed in the parent."""
    # warm the numba caches / imports in this process first (the workers do the same on their first trial)
    simulate_trial(draw_subjects(1, 1)[0], DEFAULT_PATH_TASKS[5], 1, 5)

    from sqlalchemy import select

    from backend import cohorts
    from backend.db.engine import Database
    from backend.db.models import Trial

    tmp = tempfile.TemporaryDirectory()
    url = f"sqlite:///{tmp.name}/bench.db"
    Database(url).startup()
    store_s = [0.0]
    write = cohorts.write_trials

    def timed_write(*a, **kw):
        w0 = time.perf_counter()
        try:
            return write(*a, **kw)
        finally:
            store_s[0] += time.perf_counter() - w0

    cohorts.write_trials = timed_write
    t0 = time.perf_counter()
    try:
        out = cohorts.run_cohort(url, args.subjects, args.seed, workers=args.workers, preset=args.preset)
    finally:
        cohorts.write_trials = write
    wall = time.perf_counter() - t0
    with Database(url).session() as s:
        metas = [(t.n_samples, t.params) for t in s.scalars(select(Trial).where(Trial.cohort_id == out["cohort_id"]))]
    size = sum(p.stat().st_size for p in Path(tmp.name).glob("bench.db*"))
    tmp.cleanup()
    steps = sum(n for n, _ in metas)
    sim = steps * 1e-3
    in_worker = sum(p["wall_time"] for _, p in metas)
    cpu = sum(p["cpu_time"] for _, p in metas)
    print(
        f"cohort: {args.subjects} subjects × {len(DEFAULT_PROTOCOL)} trials = {len(metas)} trials, {steps} servo "
        f"steps, {sim:.0f} s simulated ({sum(not p['completed'] for _, p in metas)} incomplete)"
    )
    print(
        f"wall time with {args.workers} workers, storing as it goes: {wall:.1f} s   (goal ≤ 20 s on an idle 2-core "
        f"machine)   os.cpu_count() = {os.cpu_count()}"
    )
    print(
        f"× real time overall: {sim / wall:.1f}×   per core (sim / (wall × workers)): "
        f"{sim / (wall * args.workers):.1f}×   per core from in-worker loop time: {sim / in_worker:.1f}×   "
        f"(goal ≥ 60× per core)"
    )
    print(
        f"CPU time in the workers: {cpu:.1f} s → {sim / cpu:.1f}× real time per CPU-second "
        f"({cpu / steps * 1e6:.1f} µs CPU per servo step, the trials' own time; encoding their chunks is not in it)"
    )
    for _, p in metas:
        if not p["completed"]:
            print(f"  incomplete: task {p['task_index']} ({p.get('end_reason', 'its planned duration ran out')})")
    print(
        f"store writes (parent, one transaction per subject, chunks encoded in the workers): {store_s[0]:.2f} s for "
        f"{steps} samples, {size / 1e6:.1f} MB   = {store_s[0] / wall:.1%} of the wall time"
    )


if __name__ == "__main__":
    main()
