"""`aclab analyse`: the whole analysis chain on the store — segments → datasets (one per task kind) →
training (HMM, StNN, SpNN, force baseline, contact time) → evaluation over time → report — and, unless
--no-headline, the held-out headline over the store's virtual cohorts (headline.json)."""

from __future__ import annotations

import argparse
import sys
import time

from backend.analysis.chain import run_chain
from backend.analysis.chain_config import ChainConfig
from backend.analysis_error import AnalysisError
from backend.db import Database
from backend.limits import workers_problem
from models.evaluation.bootstrap import B_MAX, B_MIN
from models.net_modes import DEFAULT_MODE
from models.registry import DEFAULT_CLASSIFIERS


def repeat_specs(names: list[str], mode: str) -> list[str]:
    """Classifier specs of the headline: with mode "both" each net twice ("stnn:whole", "stnn:prefixes")."""
    out = []
    for n in names:
        if n in ("stnn", "spnn"):
            out += [f"{n}:whole", f"{n}:prefixes"] if mode == "both" else [n]
        else:
            out.append(n)
    return out


def _progress():
    last = [-1.0]

    def report(fraction: float, message: str = "") -> None:
        if fraction - last[0] >= 0.05 or fraction >= 1.0:
            last[0] = fraction
            print(f"  {100 * fraction:5.1f} %  {message}", file=sys.stderr, flush=True)

    return report


def run(args: argparse.Namespace) -> int:
    names = [c.strip() for c in args.classifiers.split(",") if c.strip()]
    unknown = [c for c in names if c not in DEFAULT_CLASSIFIERS]
    if not names or unknown:
        print(
            f"aclab analyse: --classifiers: unknown {', '.join(unknown) or '(none given)'}; "
            f"choose from {', '.join(DEFAULT_CLASSIFIERS)}",
            file=sys.stderr,
        )
        return 2
    if workers_problem(args.workers):
        print(f"aclab analyse: --workers: {workers_problem(args.workers)}", file=sys.stderr)
        return 2
    if not B_MIN <= args.boot <= B_MAX:
        print(f"aclab analyse: --boot: must be a whole number from {B_MIN} to {B_MAX}", file=sys.stderr)
        return 2
    try:
        cohorts = [int(c) for c in args.cohorts.split(",") if c.strip()]
    except ValueError:
        print(f"aclab analyse: --cohorts: comma-separated cohort ids, got {args.cohorts!r}", file=sys.stderr)
        return 2
    specs = repeat_specs(names, args.mode)
    mode = DEFAULT_MODE if args.mode == "both" else args.mode
    settings = args.settings
    db = Database(settings.database_url)
    db.upgrade()
    t0 = time.perf_counter()
    try:
        config = ChainConfig(
            seed=args.seed,
            mode=mode,
            method=args.method,
            classifiers=tuple(names),
            filters={"source": args.source} if args.source else {},
            title=args.title,
            out=args.out,
            workers=args.workers,
            headline=args.headline,
            cohort_ids=tuple(cohorts) or None,
            n_boot=args.boot,
            boot_seed=args.boot_seed,
            headline_specs=tuple(specs),
            command="aclab " + " ".join(sys.argv[1:]),
        )
        out = run_chain(db.store, config, data_dir=str(settings.data_dir), progress=_progress())
    except AnalysisError as exc:
        print(f"aclab analyse: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:  # e.g. a dataset without intentional segments cannot be trained
        print(f"aclab analyse: {exc}", file=sys.stderr)
        return 1
    files = out["files"]
    for d in out["datasets"]:
        s = d["sizes"]
        print(
            f"dataset {d['id']} ({d['kind']}): train {s['train']['intentional']}+{s['train']['unintentional']}, "
            f"validation {s['validation']['intentional']}+{s['validation']['unintentional']} "
            "(intentional+unintentional)"
        )
    print("stage times: " + ", ".join(f"{k} {v:.1f} s" for k, v in out["timings"].items()))
    print(f"report {out['report_id']} in {time.perf_counter() - t0:.1f} s:")
    print(f"  HTML {files['html']}")
    print(f"  PDF  {files['pdf']}")
    print(f"  ZIP  {files['zip']}")
    print(f"  CSV  {files['folder']}/csv/ ({len(files['csv'])} files)")
    if files.get("headline"):
        print(f"  headline {files['headline']}")
    elif out.get("headline_skipped"):
        print(f"  no headline: {out['headline_skipped']}")
    return 0
