"""The replicated headline, cohorts included: simulate C fresh cohorts (12 novice subjects each), run the whole
analysis chain (segments → datasets → training → evaluation → report) on the first with --report, and the
held-out protocol over all of them (backend/analysis/replication.py: by subject, Γ from other subjects, two-level cluster
bootstrap over cohorts and subjects) into headline.json — the file docs/results.md and the README's headline
are rendered from (bench/render_readme.py).  Goal: ≤ 20 min for 5 cohorts × 12 subjects with B = 1000 on
2 cores, cohorts included.

    .venv/bin/python bench/bench_chain.py                       # 5 cohorts, seeds 101–105, into a temp store
    .venv/bin/python bench/bench_chain.py --write               # also copy headline.json to bench/results/
    .venv/bin/python bench/bench_chain.py --data DIR            # reuse (or fill) a data folder
Options: --seeds 101,102,103,104,105 (cohort seeds: fresh, never used to tune anything), --subjects N (12),
--preset P (novice), --split-seed S (0), --workers W (2), --mode whole|prefixes|both (both: the nets both
ways, side by side), --boot B (1000), --report (also the whole chain and report on the first cohort).  --write refuses a tree with uncommitted changes (the file records the
git revision it came from).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.scratch import scratch_folder  # noqa: E402

GOAL_S = 20 * 60


def simulate(data: Path, seeds: list[int], subjects: int, preset: str, workers: int) -> list[int]:
    """Simulate the cohorts missing from the store; return the cohort ids of `seeds` (in order)."""
    from sqlalchemy import select
    from sqlalchemy.orm import Session

    from backend.db import Database
    from backend.db.engine import get_engine
    from backend.db.models import Cohort

    url = f"sqlite:///{data / 'aclab.db'}"
    Database(url).upgrade()

    def stored() -> dict:
        with Session(get_engine(url)) as s:
            rows = s.scalars(select(Cohort).order_by(Cohort.id))
            return {(r.params.get("seed"), r.params.get("n_subjects"), r.params.get("preset")): r.id for r in rows}

    have = stored()
    env = dict(os.environ, ACLAB_DATA_DIR=str(data))
    env.pop("DATABASE_URL", None)
    for seed in seeds:
        if (seed, subjects, preset) in have:
            continue
        cmd = ["simulate", "--subjects", str(subjects), "--seed", str(seed), "--preset", preset]
        subprocess.run(
            [sys.executable, "-m", "backend.cli", *cmd, "--workers", str(workers)],
            env=env,
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    have = stored()
    return [have[(s, subjects, preset)] for s in seeds]


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="data folder (default: a new temporary one)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary data folder")
    ap.add_argument("--seeds", default="101,102,103,104,105", help="cohort seeds (comma-separated)")
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--preset", default="novice")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--split-seed", type=int, default=0, help="seed of the subject splits and initialisation")
    ap.add_argument("--mode", choices=("whole", "prefixes", "both"), default="both")
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--classifiers", default="hmm,stnn,spnn,baseline,contact_time")
    ap.add_argument("--report", action="store_true", help="also run the whole chain and report on the first cohort")
    ap.add_argument("--write", action="store_true", help="copy headline.json to bench/results/headline.json")
    return ap.parse_args()


def headline(args, data: Path, ids: list[int], seeds: list[int], load_start: list, rev: str) -> tuple[Path, dict]:
    """The held-out headline over the cohorts `ids` (with --report: the whole chain on the first one too)."""
    from backend.analysis.chain import run_chain
    from backend.analysis.chain_config import ChainConfig
    from backend.analysis.headline import build_headline, git_revision, write_headline
    from backend.analysis.replication import run_replication, store_cohorts
    from backend.cli.analyse import repeat_specs
    from backend.db.engine import Store
    from models.net_modes import DEFAULT_MODE

    store = Store(f"sqlite:///{data / 'aclab.db'}")
    names = args.classifiers.split(",")
    specs = repeat_specs(names, args.mode)
    mode = DEFAULT_MODE if args.mode == "both" else args.mode
    cmd = "python bench/bench_chain.py " + " ".join(sys.argv[1:])
    if not args.report:
        rep = run_replication(
            lambda f, m="": None,
            store,
            specs,
            cohort_ids=ids,
            mode=mode,
            workers=args.workers,
            n_boot=args.boot,
            seed=args.split_seed,
        )
        end = git_revision()
        head = build_headline(rep, command=cmd, load_start=load_start, revision=rev if end == rev else end)
        return write_headline(data / "headline.json", head), head["timings"]
    import models.report  # noqa: F401  (import cost outside the timings)

    first = store_cohorts(store, ids[:1])[0]["trials"]
    config = ChainConfig(
        seed=args.split_seed,
        mode=mode,
        method="subject",
        workers=args.workers,
        classifiers=tuple(names),
        filters={"trial_ids": sorted(t for ts in first.values() for t in ts)},
        title=f"bench: cohort seed {seeds[0]} ({args.subjects} subjects), by-subject split seed {args.split_seed}",
        headline=True,
        cohort_ids=tuple(ids),
        n_boot=args.boot,
        headline_specs=tuple(specs),
        command=cmd,
    )
    out = run_chain(store, config, data_dir=str(data))
    print(f"report: {out['files']['html']}")
    return Path(out["files"]["headline"]), out["timings"]


def main() -> int:
    args = _args()
    from backend.analysis.headline import git_revision, write_headline

    rev = git_revision()  # of the code that runs (the headline records it; +changes if it moves meanwhile)
    if args.write and rev.endswith("+changes"):
        print("--write: the work tree has uncommitted changes; commit first (the file records the revision)")
        return 2
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    data = scratch_folder(args.data, "aclab-bench-chain-", keep=args.keep)
    load_start = list(os.getloadavg())
    t0 = time.perf_counter()
    ids = simulate(data, seeds, args.subjects, args.preset, args.workers)
    t_sim = time.perf_counter() - t0
    print(f"cohorts: {len(seeds)} × {args.subjects} subjects ({args.preset}) in {t_sim:.1f} s (load {os.getloadavg()})")
    path, tm = headline(args, data, ids, seeds, load_start, rev)
    total = time.perf_counter() - t0
    print(f"\nstage wall times (s), {args.workers} worker(s), nets mode {args.mode}:")
    print(f"  {'cohorts':24s} {t_sim:8.1f}")
    for k in ("segments", "training wall", "evaluation", "report", "headline segments", "fits wall", "bootstrap wall"):
        if k in tm:
            print(f"  {k:24s} {tm[k]:8.1f}")
    print(
        f"  everything, cohorts included: {total:.1f} s (goal ≤ {GOAL_S} s for 5 cohorts × 12 subjects, "
        f"B = 1000: {'met' if total <= GOAL_S else 'NOT met'}); load {load_start} at the start, "
        f"{list(os.getloadavg())} at the end"
    )
    head = json.loads(path.read_text())
    head["timings"].update(cohorts=t_sim, total=total)
    head["machine"]["load_start"] = [round(x, 2) for x in load_start]
    write_headline(path, head)
    print(f"headline: {path}")
    if args.write:
        dest = ROOT / "bench" / "results" / "headline.json"
        dest.write_text(path.read_text())
        print(f"written: {dest.relative_to(ROOT)} (render with python bench/render_readme.py)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
