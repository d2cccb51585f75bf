"""Whole analysis chain on the default 12-subject virtual cohort: wall time per stage
(segments → datasets → training → evaluation → report; goal ≤ 120 s for everything after the cohort exists),
the repeats (split + training + evaluation, R seeds × random and by-subject splits, in parallel processes;
goal ≤ 8 min for R = 5), the cluster bootstrap, and headline.json — the file the result tables (README, docs/results.md) are
rendered from (bench/render_readme.py).

    .venv/bin/python bench/bench_chain.py                 # simulates the cohort into a temp store first
    .venv/bin/python bench/bench_chain.py --data DIR      # reuse a data folder that already holds a cohort
    .venv/bin/python bench/bench_chain.py --data DIR --write   # also copy headline.json to bench/results/
Options: --subjects N (12), --seed S (cohort seed, 1), --split-seed S (the report's split, 0),
--workers W (processes, 2), --mode whole|prefixes|both (both: the repeats train the nets both ways),
--repeats R (5), --boot B (1000).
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
    ap.add_argument("--split-seed", type=int, default=0, help="split (and init) seed of the report's chain")
    ap.add_argument("--mode", choices=("whole", "prefixes", "both"), default="both")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--classifiers", default="hmm,stnn,spnn,baseline,contact_time")
    ap.add_argument("--write", action="store_true", help="copy headline.json to bench/results/headline.json")
    args = ap.parse_args()

    data = Path(args.data) if args.data else Path(tempfile.mkdtemp(prefix="aclab-bench-chain-"))
    url = f"sqlite:///{data / 'aclab.db'}"
    if not args.data:
        env = dict(os.environ, ACLAB_DATA_DIR=str(data))
        env.pop("DATABASE_URL", None)
        t = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "backend.cli",
                "simulate",
                "--subjects",
                str(args.subjects),
                "--seed",
                str(args.seed),
                "--workers",
                str(args.workers),
            ],
            env=env,
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        print(f"cohort: {args.subjects} subjects simulated in {time.perf_counter() - t:.1f} s (not in the goal)")

    import models.report  # noqa: F401  (import cost outside the timings)
    from backend.analysis.chain import run_chain
    from backend.cli.analyse import repeat_specs
    from backend.db import Database
    from models.net_modes import DEFAULT_MODE

    Database(url).upgrade()
    names = args.classifiers.split(",")
    cmd = "python bench/bench_chain.py " + " ".join(sys.argv[1:])
    out = run_chain(
        lambda f, m="": None,
        url,
        str(data),
        seed=args.split_seed,
        mode=DEFAULT_MODE if args.mode == "both" else args.mode,
        workers=args.workers,
        classifiers=names,
        title=f"bench: {args.subjects}-subject cohort seed {args.seed}, split seed {args.split_seed}",
        repeats=args.repeats,
        n_boot=args.boot,
        repeat_specs=repeat_specs(names, args.mode),
        command=cmd,
        cohort={"seed": args.seed, "subjects": args.subjects},
    )
    tm = out["timings"]
    print(f"\nstage wall times (s), {args.workers} training worker(s), nets mode {args.mode}:")
    for k in ("segments", "split", "reload segments", "training wall", "evaluation", "repeats", "report", "total"):
        if k in tm:
            print(f"  {k:18s} {tm[k]:8.2f}")
    print(
        "  training per classifier (sum over both datasets, s): "
        + ", ".join(
            f"{k[9:]} {v:.1f}"
            for k, v in tm.items()
            if k.startswith("training ") and k not in ("training wall", "training cpu-sum")
        )
    )
    goal = tm["total"] - tm.get("repeats", 0.0)
    print(
        f"  chain after the cohort (without the repeats): {goal:.1f} s (goal ≤ 120 s: {'met' if goal <= 120 else 'NOT met'})"
    )
    if "repeats" in tm:
        print(
            f"  repeats: {args.repeats} × 2 splits in {tm['repeats']:.1f} s (goal ≤ 480 s: "
            f"{'met' if tm['repeats'] <= 480 else 'NOT met'}); load average {os.getloadavg()}"
        )
    for d in out["datasets"]:
        s = d["sizes"]
        print(
            f"dataset {d['kind']}: train {s['train']['intentional']} int + {s['train']['unintentional']} unint, "
            f"validation {s['validation']['intentional']} int + {s['validation']['unintentional']} unint"
        )

    import csv

    rows = list(csv.reader(open(Path(out["files"]["folder"]) / "csv" / "headline_tmin.csv")))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    print("\nheadline: t_min s (penetration mm) at Se > 90 % — this cohort beside the thesis (human data); * = not met")
    for r in rows:
        print("  " + " | ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"\nreport: {out['files']['html']}")
    if out["files"].get("headline"):
        # the cohort's calibration table is docs/calibration/<preset>.json (aclab calibrate), rendered into
        # docs/calibration.md; headline.json holds the analysis only
        path = Path(out["files"]["headline"])
        print(f"headline: {path}")
        if args.write:
            dest = ROOT / "bench" / "results" / "headline.json"
            dest.parent.mkdir(exist_ok=True)
            dest.write_text(path.read_text())
            print(f"written: {dest.relative_to(ROOT)} (render the README with python bench/render_readme.py)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
