"""End to end: `aclab simulate --subjects N --workers W` as a child process (start-up, subjects, servo steps,
store writes), × real time per CPU second of the whole process tree (goal ≥ 200× at 4 subjects, 1 worker).

CPU time = user + system time of the CLI process and every worker it spawned and joined
(resource.getrusage(RUSAGE_CHILDREN) before/after); simulated time = the stored trials' samples × T, read
back from the SQLite file the run wrote (a fresh temporary data folder).  Prints the machine load beside.

    .venv/bin/python bench/bench_simulate_e2e.py [--subjects 4] [--workers 1] [--seed 1] [--preset novice]
                                                 [--repeats 3]   (the median run is the figure)
"""

from __future__ import annotations

import argparse
import os
import resource
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402


def run_once(a: argparse.Namespace) -> tuple[int, float, float, float, float, float]:
    """One `aclab simulate` in a fresh data folder: (trials, simulated s, wall s, CPU s, load before, after)."""
    with tempfile.TemporaryDirectory(prefix="aclab-e2e-") as tmp:
        env = {**os.environ, "ACLAB_DATA_DIR": tmp}
        env.pop("DATABASE_URL", None)
        cmd = [sys.executable, "-m", "backend.cli", "simulate", "--subjects", str(a.subjects)]
        cmd += ["--workers", str(a.workers), "--seed", str(a.seed), "--preset", a.preset]
        load0 = os.getloadavg()[0]
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - w0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        load1 = os.getloadavg()[0]
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        with sqlite3.connect(Path(tmp) / "aclab.db") as con:
            n_trials, n_samples = con.execute("SELECT COUNT(*), SUM(n_samples) FROM trials").fetchone()
    return n_trials, n_samples * 1e-3, wall, cpu, load0, load1


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=4)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--preset", default="novice")
    ap.add_argument("--repeats", type=int, default=3, help="runs, one after another (the median is the figure)")
    a = ap.parse_args()
    print(header())
    runs = [run_once(a) for _ in range(max(1, a.repeats))]
    n_trials, sim = runs[0][0], runs[0][1]
    print(
        f"aclab simulate --subjects {a.subjects} --workers {a.workers} --seed {a.seed} --preset {a.preset}: "
        f"{n_trials} trials, {sim:.1f} s simulated"
    )
    for k, (_, s, wall, cpu, l0, l1) in enumerate(runs, 1):
        print(
            f"  run {k}: wall {wall:6.1f} s   CPU (whole process tree, start-up included) {cpu:6.1f} s   "
            f"{s / cpu:6.1f}× per CPU second   {s / wall:6.1f}× wall clock   load (1 min) {l0:.1f} → {l1:.1f}"
        )
    cpu = statistics.median(r[3] for r in runs)
    wall = statistics.median(r[2] for r in runs)
    loads = [x for r in runs for x in r[4:]]
    print(f"  median of {len(runs)}: wall {wall:6.1f} s   CPU (whole process tree, start-up included) {cpu:6.1f} s")
    print(
        f"  × real time per CPU second: {sim / cpu:6.1f}×   (goal ≥ 200×)   × real time wall clock: {sim / wall:6.1f}×"
    )
    print(f"  load average (1 min) before {loads[0]:.1f}, after {loads[-1]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
