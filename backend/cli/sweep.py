"""`aclab sweep`: a virtual cohort plus the analysis chain per point of a parameter grid (backend/sweeps.py),
one progress line per point, then the report files (backend/analysis/sweep_report.py)."""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext

from backend.analysis.sweep_report import write_sweep_report
from backend.cohorts import SerialExecutor
from backend.db.engine import Database
from backend.engine import dask_executor
from backend.sweeps import SweepError, SweepGrid, create_sweep, run_sweep

FLAGS = {
    "tube_radius": "--tube-radius",
    "stiffness": "--stiffness",
    "preset": "--preset",
    "seeds": "--seeds",
    "subjects": "--subjects",
    "protocol": "--protocol",
    "classifiers": "--classifiers",
    "n_boot": "--boot",
    "points": "(the grid)",
}


def _list(text: str | None, kind, flag: str) -> list | None:
    """A comma-separated list; an empty entry ("0.3,, 0.8", a trailing comma) or a bad value is refused."""
    if text is None:
        return None
    what = "numbers" if kind is float else "whole numbers" if kind is int else "names"
    parts = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise SweepError(flag, f"must be comma-separated {what} without empty entries, got {text!r}")
    try:
        return [kind(p) for p in parts]
    except ValueError:
        raise SweepError(flag, f"must be comma-separated {what}, got {text!r}") from None


def _fig(f: dict | None) -> str:
    if not f or f.get("value") is None:
        return "—"
    ci = f" [{f['lo']:.3g}, {f['hi']:.3g}]" if f.get("lo") is not None and f.get("hi") is not None else ""
    return f"{f['value']:.3g}{ci}"


def _print_point(p: dict) -> None:
    r = p["results"]
    print(f"{p['label']}: cohort {p['cohort_id']}, {r.get('trials', 0)} trials, {p['status']}", flush=True)
    if p["status"] != "done":
        print(f"    {r.get('error')}", flush=True)
        return
    for kind, fig in sorted(r["kinds"].items()):
        for name, f in fig["classifiers"].items():
            print(f"    {kind} {name}: latency {_fig(f.get('latency'))} s, AUC {_fig(f.get('auc'))}", flush=True)


def run(args: argparse.Namespace) -> int:
    settings = args.settings
    try:
        grid = SweepGrid(
            tube_radius=_list(args.tube_radius, float, "tube_radius"),
            stiffness=_list(args.stiffness, float, "stiffness"),
            preset=_list(args.preset, str, "preset") or [],
            seeds=_list(args.seeds, int, "seeds") or [],
            subjects=args.subjects,
            protocol=args.protocol,
            classifiers=_list(args.classifiers, str, "classifiers") or [],
            method=args.method,
            n_boot=args.boot,
            boot_seed=args.boot_seed,
        )
        if args.workers < 1:
            raise SweepError("workers", "must be at least 1")
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        db = Database(settings.database_url)
        db.startup()
        sweep_id = create_sweep(db.url, grid, args.name, command="aclab " + " ".join(sys.argv[1:]))
    except SweepError as exc:
        flag = FLAGS.get(exc.field.split(".")[0], "--" + exc.field.split(".")[0].replace("_", "-"))
        print(f"aclab sweep: {flag} ({exc.field}): {exc.reason}", file=sys.stderr)
        return 2
    n = len(grid.points())
    print(f"sweep {sweep_id}: {n} points × {grid.subjects} subjects (protocol {args.protocol})", flush=True)
    if args.dask:
        engine = dask_executor(None, args.workers)
    elif args.workers > 1:
        engine = ProcessPoolExecutor(max_workers=args.workers)
    else:
        engine = nullcontext(None)
    with engine as executor:
        out = run_sweep(
            db.url,
            sweep_id,
            executor=executor or SerialExecutor(),
            on_point=_print_point,
            max_trial_s=settings.max_trial_s,
        )
    files = write_sweep_report(db.url, sweep_id, settings.data_dir, args.out)
    print(f"sweep {sweep_id}: {out['points']} points, {out['failed']} failed; report:")
    for k in ("html", "csv", "json"):
        print(f"  {k.upper():4} {files[k]}")
    return 0
