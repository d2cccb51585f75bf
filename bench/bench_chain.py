"""Whole analysis chain on the default 12-subject virtual cohort: wall time per stage
(segments → datasets → training → evaluation → report; goal ≤ 120 s for everything after the cohort exists)
and the headline table (t_min per classifier and Sp level, both task kinds) beside the thesis's.

    .venv/bin/python bench/bench_chain.py                 # simulates the cohort into a temp store first
    .venv/bin/python bench/bench_chain.py --data DIR      # reuse a data folder that already holds a cohort
Options: --subjects N (12), --seed S (1), --workers W (training processes, 2), --mode whole|prefixes.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="data folder with an existing cohort (default: simulate one)")
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--mode", choices=("whole", "prefixes"), default="whole")
    args = ap.parse_args()

    data = Path(args.data) if args.data else Path(tempfile.mkdtemp(prefix="aclab-bench-chain-"))
    url = f"sqlite:///{data / 'aclab.db'}"
    if not args.data:
        env = dict(os.environ, ACLAB_DATA_DIR=str(data))
        env.pop("DATABASE_URL", None)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "backend.cli", "simulate", "--subjects", str(args.subjects),
                        "--seed", str(args.seed), "--workers", str(args.workers)], env=env, cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL)
        print(f"cohort: {args.subjects} subjects simulated in {time.perf_counter() - t:.1f} s (not in the goal)")

    import models.report  # noqa: F401  (import cost outside the timings)
    from backend.analysis.reports import run_chain
    from backend.db import Database

    Database(url).upgrade()
    out = run_chain(lambda f, m="": None, url, str(data), seed=args.seed, mode=args.mode, workers=args.workers,
                    title=f"bench: {args.subjects}-subject cohort, seed {args.seed}")
    tm = out["timings"]
    print(f"\nstage wall times (s), {args.workers} training worker(s), nets mode {args.mode}:")
    for k in ("segments", "split", "reload segments", "training wall", "evaluation", "report", "total"):
        print(f"  {k:18s} {tm[k]:8.2f}")
    print("  training per classifier (sum over both datasets, s): "
          + ", ".join(f"{k[9:]} {v:.1f}" for k, v in tm.items() if k.startswith("training ")
                      and k not in ("training wall", "training cpu-sum")))
    goal = tm["total"]
    print(f"  after the cohort: {goal:.1f} s (goal ≤ 120 s: {'met' if goal <= 120 else 'NOT met'})")
    for d in out["datasets"]:
        s = d["sizes"]
        print(f"dataset {d['kind']}: train {s['train']['intentional']} int + {s['train']['unintentional']} unint, "
              f"validation {s['validation']['intentional']} int + {s['validation']['unintentional']} unint")

    import csv

    rows = list(csv.reader(open(Path(out["files"]["folder"]) / "csv" / "headline_tmin.csv")))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    print("\nheadline: t_min s (penetration mm) at Se > 90 % — this cohort beside the thesis (human data); * = not met")
    for r in rows:
        print("  " + " | ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"\nreport: {out['files']['html']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
