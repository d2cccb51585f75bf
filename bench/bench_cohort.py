"""Bench: the default virtual cohort (12 subjects × 20 trials of the default protocol) through the real servo
loop, and where the time goes.

Prints: wall time with N workers (goal ≤ 20 s on an idle 2-core machine), simulated seconds, × real time overall and per
core (goal ≥ 60× per core), the per-trial split of the servo step vs the virtual subject's hand model
(timed by wrapping HandInput.hand on one path and one target trial in this process), and the time to
store the whole cohort through the store's bulk writer into a fresh SQLite file (one writer in the parent,
one transaction per subject) — the three candidates for "what dominates".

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
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.header import header  # noqa: E402
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_PROTOCOL, DEFAULT_TARGET_TASKS  # noqa: E402
from device.virtual import cohort as cohort_mod  # noqa: E402
from device.virtual.cohort import simulate_cohort, simulate_trial  # noqa: E402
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

    # warm the numba caches / imports in this process first (the workers do the same on their first trial)
    simulate_trial(draw_subjects(1, 1)[0], DEFAULT_PATH_TASKS[5], 1, 5)

    from backend.db.engine import Database
    from backend.db.sample_writer import write_trials

    tmp = tempfile.TemporaryDirectory()
    db = Database(f"sqlite:///{tmp.name}/bench.db")
    db.upgrade()
    metas, pending, store_s = [], [], 0.0
    n_tasks = len(DEFAULT_PROTOCOL)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for _subj, _task, samples, meta in simulate_cohort(
            args.subjects, args.seed, executor=ex, population=args.preset
        ):
            metas.append(meta)
            pending.append(
                dict(
                    samples=samples,
                    source="virtual",
                    params={"seed": args.seed},
                    task_snapshot={"kind": meta["task_kind"], "spec": meta["task_spec"]},
                )
            )
            if meta["task_index"] == n_tasks - 1:  # like backend/cohorts.py: one transaction per subject
                w0 = time.perf_counter()
                write_trials(db.engine, pending)
                store_s += time.perf_counter() - w0
                pending = []
    wall = time.perf_counter() - t0
    size = sum(p.stat().st_size for p in Path(tmp.name).glob("bench.db*"))
    tmp.cleanup()
    sim = sum(m["duration"] for m in metas)
    in_worker = sum(m["wall_time"] for m in metas)
    cpu = sum(m["cpu_time"] for m in metas)
    steps = sum(m["n_samples"] for m in metas)
    print(
        f"cohort: {args.subjects} subjects × 20 trials = {len(metas)} trials, {steps} servo steps, "
        f"{sim:.0f} s simulated ({sum(not m['completed'] for m in metas)} incomplete)"
    )
    print(
        f"wall time with {args.workers} workers, storing as it goes: {wall:.1f} s   (goal ≤ 20 s on an idle 2-core machine)"
        f"   os.cpu_count() = {os.cpu_count()}"
    )
    print(
        f"× real time overall: {sim / wall:.1f}×   per core (sim / (wall × workers)): "
        f"{sim / (wall * args.workers):.1f}×   per core from in-worker loop time: {sim / in_worker:.1f}×   "
        f"(goal ≥ 60× per core)"
    )
    print(
        f"CPU time in the workers: {cpu:.1f} s → {sim / cpu:.1f}× real time per CPU-second "
        f"({cpu / steps * 1e6:.1f} µs CPU per servo step; wall {in_worker / steps * 1e6:.1f} µs — the gap is "
        f"time the workers were descheduled by other load);  projected wall on {args.workers} idle cores: "
        f"{cpu / args.workers:.1f} s"
    )
    for m in metas:
        if not m["completed"]:
            print(
                f"  incomplete: subject {m['subject']} task {m['task_index']} ({m['task_kind']}) "
                f"stopped at the {m['duration']:.0f} s cap"
            )
    print(
        f"store writes (parent, one transaction per subject): {store_s:.2f} s for {steps} samples "
        f"({steps / store_s / 1e6:.2f} M samples/s), {size / 1e6:.1f} MB   = {store_s / wall:.1%} of the wall time"
    )


if __name__ == "__main__":
    main()
