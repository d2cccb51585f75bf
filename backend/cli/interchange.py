"""`aclab export` and `aclab import`: study folders of Parquet trial files (docs/interchange.md)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from backend.db.engine import Database
from backend.interchange.export import export_study
from backend.interchange.importer import import_path
from backend.interchange.limits import ImportLimits
from backend.interchange.trial_file import InterchangeError


def export(args: argparse.Namespace) -> int:
    settings = args.settings
    Database(settings.database_url).upgrade()
    ids = [int(x) for x in args.trials.split(",") if x.strip()] if args.trials else None
    try:
        manifest = export_study(
            settings.database_url, Path(args.out), protocol=args.protocol, cohort=args.cohort, trial_ids=ids
        )
    except InterchangeError as exc:
        print(f"aclab export: {exc}", file=sys.stderr)
        return 2
    print(
        f"exported {manifest['n_trials']} trials to {args.out} (manifest.json: {len(manifest['files'])} files "
        f"with sha256)"
    )
    return 0


def import_(args: argparse.Namespace) -> int:
    settings = args.settings
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    Database(settings.database_url).upgrade()
    t0 = time.perf_counter()
    try:
        out = import_path(settings.database_url, Path(args.path), limits=ImportLimits.from_settings(settings))
    except InterchangeError as exc:
        print(f"aclab import: {exc}", file=sys.stderr)
        return 2
    dt = time.perf_counter() - t0
    derived = ", ".join(out["derived"]) or "none"
    first = f"first id {out['trial_ids'][0]}; " if out["trial_ids"] else ""
    print(
        f"imported {out['trials']} trials ({out['samples']} samples, {dt:.1f} s) as source 'imported'; "
        f"{first}channels derived: {derived}"
    )
    for w in out["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    if out["skipped"]:
        print(f"skipped {len(out['skipped'])} file(s) whose samples are already stored (nothing duplicated):")
        for s in out["skipped"]:
            print(f"  {s['file']}: {s['reason']}")
    return 0
