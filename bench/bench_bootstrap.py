"""The headline's bootstrap: the held-out figures of one task kind over C cohorts with the two-level cluster
bootstrap (cohorts, then subjects within each calibration/test group), B = 1000 (goal ≤ 60 s of CPU: the
headline runs four such evaluations, two at a time, so its bootstrap takes about twice that on 2 idle cores).

Each cohort is shaped like a default novice cohort's held-out half of one task kind (6 subjects, 2 groups of 3
that calibrate each other, ~210 + ~210 segments, the 119-time grid) with synthetic scores for seven
recognisers; it times models.evaluation.heldout.evaluate_cohorts (every figure, every paired difference, the
per-cohort intervals).  The headline runs four such evaluations (2 task kinds × truth/labels), two at a time.

`--against REV` runs the same evaluation with that revision's code (`git archive`, this tree's .venv) in a
child process beside it and compares every point value and interval bit for bit.

    .venv/bin/python bench/bench_bootstrap.py [--B 1000] [--cohorts 5] [--classifiers 7] [--against REV]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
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


def run(B: int, n_cohorts: int, n_classifiers: int, out: str | None = None):
    """(result, wall s, CPU s) of evaluate_cohorts over the synthetic cohorts (seed 0); `out`: save the arrays."""
    from models.evaluation import default_times
    from models.evaluation.heldout import evaluate_cohorts

    rng = np.random.default_rng(0)
    times = default_times()
    names = NAMES[:n_classifiers]
    cohorts = [cohort(rng, names, times, f"c{i}") for i in range(n_cohorts)]
    t0, c0 = time.perf_counter(), time.process_time()
    res = evaluate_cohorts(cohorts, n_boot=B, seed=0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if out:
        np.savez(out, **{k: getattr(res.boot, k) for k in ARRAYS})
    return res, wall, cpu


ARRAYS = ("point", "lo", "hi", "cohort_point", "cohort_lo", "cohort_hi")
CHILD = (
    "import sys; sys.path.insert(0, {tree!r}); from bench.bench_bootstrap import run; r = run({a}); print(r[1], r[2])"
)


def against(rev: str, args, res) -> str:
    """The same evaluation with `rev`'s code in a child process: its times and whether every array is equal."""
    from bench.bench_report import _export

    with tempfile.TemporaryDirectory(prefix="aclab-bootstrap-") as tree:
        short = _export(rev, Path(tree))
        here = Path(__file__).resolve()  # this harness (run, cohort) over that revision's models/
        (Path(tree) / "bench" / here.name).write_text(here.read_text(encoding="utf-8"), encoding="utf-8")
        out = str(Path(tree) / "boot.npz")
        code = CHILD.format(tree=tree, a=f"{args.B}, {args.cohorts}, {args.classifiers}, {out!r}")
        env = dict(os.environ, PYTHONPATH=tree)
        done = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)
        if done.returncode:
            raise SystemExit(done.stderr[-2000:])
        wall, cpu = (float(x) for x in done.stdout.split()[-2:])
        old = np.load(out)
        same = all(np.array_equal(old[k], getattr(res.boot, k), equal_nan=True) for k in ARRAYS)
    return (
        f"  git {short} beside it: wall {wall:.1f} s, CPU {cpu:.1f} s; every point value and interval the same "
        f"bit for bit: {'yes' if same else 'NO'}"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--B", type=int, default=1000)
    ap.add_argument("--cohorts", type=int, default=5)
    ap.add_argument("--classifiers", type=int, default=7)
    ap.add_argument("--against", default=None, help="git revision to run beside this tree")
    args = ap.parse_args()
    print(header())
    res, wall, cpu = run(args.B, args.cohorts, args.classifiers)
    n = sum(s["intentional"] + s["unintentional"] for s in res.settings["sizes"])
    print(
        f"two-level cluster bootstrap: B = {args.B}, {args.classifiers} classifiers, {args.cohorts} cohorts, {n} "
        f"segments, {len(res.curves['times'])} times, {len(res.keys)} figures with intervals"
    )
    print(
        f"  wall {wall:.1f} s, CPU {cpu:.1f} s (goal ≤ {GOAL_CPU_S:g} s CPU: {'met' if cpu <= GOAL_CPU_S else 'NOT met'}); "
        f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}"
    )
    if args.against:
        print(against(args.against, args, res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
