"""`aclab analyse` of the default cohort, end to end (issue 31: "≤ 60 s wall, report included, with
intervals"): a fresh SQLite store gets the default virtual cohort (`aclab simulate --subjects 12 --seed 1`,
not timed), then `aclab analyse` with its defaults (segments, datasets, training, evaluation, the held-out
headline over the store's cohort with B = 1000, the report) runs as a child process: its wall time and the
CPU of its whole process tree (the job's pool workers included), the machine load before and after.

    .venv/bin/python bench/bench_analyse.py [--rounds 1] [-- extra aclab analyse args]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402

GOAL_S = 60.0


def _aclab(data: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "ACLAB_DATA_DIR": str(data)}
    env.pop("DATABASE_URL", None)
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=1, help="fresh stores, each analysed once (median)")
    ap.add_argument("extra", nargs="*", help="extra arguments for aclab analyse (after --)")
    args = ap.parse_args()
    print(header(), flush=True)
    walls = []
    for k in range(max(1, args.rounds)):
        with tempfile.TemporaryDirectory() as tmp:
            data = Path(tmp)
            t0 = time.perf_counter()
            _aclab(data, "simulate", "--subjects", "12", "--seed", "1")
            t_sim = time.perf_counter() - t0
            load0, cpu0 = os.getloadavg()[0], _children_cpu()
            t0 = time.perf_counter()
            out = _aclab(data, "analyse", *args.extra)
            wall = time.perf_counter() - t0
            cpu = _children_cpu() - cpu0
            load1 = os.getloadavg()[0]
            reports = list((data / "reports").glob("*/index.html")) if (data / "reports").exists() else []
            headline = list((data / "reports").glob("*/headline.json")) if (data / "reports").exists() else []
        walls.append(wall)
        last = [ln for ln in out.stdout.splitlines() if ln.strip()][-3:]
        print(
            f"  round {k + 1}: aclab analyse {' '.join(args.extra)} — {wall:.1f} s wall, {cpu:.1f} s CPU of its process "
            f"tree; report written: {'yes' if reports else 'NO'}, headline.json: {'yes' if headline else 'no'}; "
            f"load (1 min) {load0:.2f} → {load1:.2f} (cohort simulated first in {t_sim:.0f} s, not timed)",
            flush=True,
        )
        for ln in last:
            print(f"      | {ln}")
    med = statistics.median(walls)
    print(
        f"median of {len(walls)}: aclab analyse {med:.1f} s wall (goal ≤ {GOAL_S:g} s: "
        f"{'met' if med <= GOAL_S else 'NOT met'}); load {os.getloadavg()[0]:.2f} at the end, {os.cpu_count()} CPUs"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
