"""`aclab sweep`: a virtual cohort plus the analysis chain per point of a parameter grid (backend/sweeps.py),
one progress line per point, then the report files (backend/analysis/sweep_report.py).  The points run in a
pool of --workers processes, on a local Dask cluster (--dask) or a Dask scheduler (--scheduler), whole points
at once (cohort and analysis), so a sweep scales with the workers."""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext

from backend.analysis.sweep_report import write_sweep_report
from backend.db.engine import Database, shown_url
from backend.db.models import Sweep
from backend.engine import DaskEngine, DaskEngineError, dask_executor
from backend.interrupts import interrupt_on_signals
from backend.limits import workers_problem
from backend.sweeps import SweepError, SweepGrid, create_sweep, run_sweep, store_probe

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
        problem = workers_problem(args.workers)
        if problem and not (args.scheduler and args.workers >= 1):  # local CPUs bound
            raise SweepError("workers", problem)
        if not 0 < args.worker_timeout <= 86400:
            raise SweepError("worker_timeout", "must be a number of seconds in (0, 86400]")
        if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://", "inproc://")):
            raise SweepError(
                "scheduler", f"must be a Dask scheduler address like tcp://HOST:PORT, got {args.scheduler!r}"
            )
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
    interrupt_on_signals()  # a `kill` ends it like Ctrl-C, never mid-write: the sweep is marked interrupted
    try:
        with _engine(args) as executor:
            if isinstance(executor, DaskEngine):
                _check_store(executor, db.url, sweep_id)
            out = run_sweep(
                db.url, sweep_id, executor=executor, on_point=_print_point, max_trial_s=settings.max_trial_s
            )
    except DaskEngineError as exc:  # no worker left, workers that differ, or that cannot reach the store
        print(f"aclab sweep: {'--scheduler' if args.scheduler else '--dask'}: {exc}", file=sys.stderr)
        _mark(db, sweep_id, exc)
        return 1
    except OSError as exc:  # the scheduler cannot be reached
        print(f"aclab sweep: --scheduler: {exc}", file=sys.stderr)
        _mark(db, sweep_id, exc)
        return 2
    except KeyboardInterrupt:
        print(f"aclab sweep: interrupted; sweep {sweep_id} marked interrupted", file=sys.stderr)
        return 130
    files = write_sweep_report(db.store, sweep_id, settings.data_dir, args.out)
    print(f"sweep {sweep_id}: {out['points']} points, {out['failed']} failed; report:")
    for k in ("html", "csv", "json"):
        print(f"  {k.upper():4} {files[k]}")
    return 0


def _engine(args: argparse.Namespace):
    """Where the points run: a Dask scheduler, a local Dask cluster, a pool of --workers processes, or here."""
    if args.scheduler is not None:
        return dask_executor(args.scheduler, args.workers, args.worker_timeout)
    if args.dask:
        return dask_executor(None, args.workers, args.worker_timeout)
    return ProcessPoolExecutor(max_workers=args.workers) if args.workers > 1 else nullcontext(None)


def _check_store(engine: DaskEngine, url: str, sweep_id: int) -> None:
    """Every Dask worker must reach this store: the points write their rows there themselves."""
    answers = engine.client.run(store_probe, url, sweep_id)
    bad = {w: a for w, a in sorted(answers.items()) if a != "ok"}
    if bad:
        raise DaskEngineError(
            f"the Dask workers must reach the store ({shown_url(url)}) to run the sweep's points: "
            + "; ".join(f"worker {w}: {a}" for w, a in bad.items())
            + " (use a PostgreSQL DATABASE_URL that every worker can reach)"
        )


def _mark(db: Database, sweep_id: int, exc: BaseException) -> None:
    """A sweep that never ran a point (the engine refused it) is failed, with the reason."""
    with db.session() as s, s.begin():
        row = s.get(Sweep, sweep_id)
        if row is not None and (row.meta or {}).get("status") in ("pending", "running"):
            row.meta = {**(row.meta or {}), "status": "failed", "error": f"{type(exc).__name__}: {exc}"[:500]}
