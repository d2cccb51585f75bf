"""A 24-point sweep of 6 subjects end to end (issue 31: "≤ 10 min on 2 cores"): `aclab sweep` on a fresh
SQLite store over 3 tube radii × 2 stiffnesses × 2 presets × 2 cohort seeds of the default protocol, with the
sweep's defaults otherwise (6 subjects per point, classifiers baseline, contact_time, hmm, B = 200, 2
workers) — every point's cohort, analysis chain and the sweep's report.  Wall time, the CPU of the process
tree, the points done, the load.

    .venv/bin/python bench/bench_sweep.py [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402

GOAL_S = 600.0
GRID = ["--tube-radius", "0.0005,0.001,0.002", "--stiffness", "300,800", "--preset", "novice,expert", "--seeds", "1,2"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(header(), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "ACLAB_DATA_DIR": tmp}
        env.pop("DATABASE_URL", None)
        cmd = [sys.executable, "-m", "backend.cli", "sweep", *GRID, "--workers", str(args.workers)]
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        if out.returncode != 0:
            print(out.stdout[-2000:], out.stderr[-2000:])
            return 1
    text = out.stdout + out.stderr
    done = re.findall(r"(\d+)/(\d+) points", text)
    print(f"aclab sweep {' '.join(GRID)} --workers {args.workers}")
    print("  " + "\n  ".join(ln for ln in out.stdout.splitlines()[-4:] if ln.strip()))
    print(
        f"24-point sweep of 6 subjects: {wall:.1f} s wall ({wall / 60:.1f} min), {r.ru_utime + r.ru_stime:.1f} s CPU "
        f"of the process tree; points reported done: {done[-1][0] + '/' + done[-1][1] if done else 'see above'}; "
        f"goal ≤ {GOAL_S / 60:g} min: {'met' if wall <= GOAL_S else 'NOT met'}; load {load0:.2f} → "
        f"{os.getloadavg()[0]:.2f}, {os.cpu_count()} CPUs"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
