"""Sweeps (issue 18 §2): a grid of task and population parameters, one virtual cohort plus the analysis chain
per grid point, results in the store (tables `sweeps`, `sweep_points`) and a sweep report.

Grid (SI units): `tube_radius` (m, path tasks' tube r) × `stiffness` (N/m, every task's K) × `preset`
(population of device.virtual.params.PRESETS) × `seeds` (cohort seeds).  A parameter left out (None) keeps
the protocol's own values; a given list must not be empty.  Per point, in order:

1. the protocol's tasks with the point's r and K, stored as tasks of a protocol "sweep <id> r … K …" (one
   per (r, K) pair, shared by the presets and seeds);
2. a cohort of `subjects` virtual subjects on it (backend.cohorts.run_cohort), simulated where the point
   runs: with a process pool or Dask (`aclab sweep --workers`, `--dask`, `--scheduler`) whole points run in
   parallel, each on one worker; serially in the job's process for a sweep started from the API;
3. segments → one dataset per task kind (split `method`, the point's seed) → the `classifiers` fitted on the
   training half → evaluation on the validation half (backend.analysis.datasets, training, evaluation_store);
4. the figures with cluster-bootstrap intervals over subjects (backend.analysis.sweep_report.point_figures).

A point whose analysis cannot run (e.g. a dataset without both classes) is stored "failed" with the reason;
the sweep goes on.  `run_sweep` validates the whole grid (SweepError(field, reason)) before storing anything.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, as_completed
from pathlib import Path

from sqlalchemy import select

from backend.analysis.datasets import build_datasets
from backend.analysis.evaluation_store import evaluate_models
from backend.analysis.progress import no_progress, scaled
from backend.analysis.sweep_report import point_figures
from backend.analysis.training import train
from backend.analysis_error import AnalysisError
from backend.cohorts import CohortError, SerialExecutor, protocol_tasks, run_cohort
from backend.db.engine import Database, Store
from backend.db.models import Protocol, ProtocolTask, Sweep, SweepPoint, Task, Trial
from backend.schemas.sweeps import MAX_POINTS, SWEEP_CLASSIFIERS, SWEEPABLE  # noqa: F401  (re-exported for tests)
from backend.sweep_grid import SweepError, SweepGrid, check_geometry, check_grid, point_label, point_specs  # noqa: F401
from device.tasks import spec_kind, spec_to_dict


def _protocol_for(db: Database, sweep_id: int, specs, names, r, k) -> int:
    """The protocol of one (r, K) pair of a sweep (created on first use)."""
    pname = f"sweep {sweep_id}: {point_label(r, k)}"
    with db.session() as s, s.begin():
        p = s.scalar(select(Protocol).where(Protocol.name == pname))
        if p is not None:
            return p.id
        tasks = []
        for sp, name in zip(point_specs(specs, r, k), names):
            t = Task(kind=str(spec_kind(sp)), name=f"{name} [{point_label(r, k)}]"[:200], spec=spec_to_dict(sp))
            s.add(t)
            tasks.append(t)
        s.flush()
        p = Protocol(name=pname)
        p.items = [ProtocolTask(position=i, task_id=t.id) for i, t in enumerate(tasks)]
        s.add(p)
        s.flush()
        return p.id


def _task_names(db: Database, task_ids: list[int]) -> list[str]:
    """The names of a protocol's tasks (a task deleted meanwhile is a SweepError on `protocol`)."""
    with db.session() as s:
        rows = [(tid, s.get(Task, tid)) for tid in task_ids]
    missing = [tid for tid, row in rows if row is None]
    if missing:
        raise SweepError("protocol", f"task(s) {', '.join(map(str, missing))} no longer exist")
    return [row.name for _, row in rows if row is not None]


def create_sweep(database_url: str, grid: SweepGrid, name: str | None = None, command: str = "") -> int:
    """Validate the grid and store the sweep with its pending points; returns the sweep id."""
    check_grid(grid)
    db = Database(database_url)
    try:
        protocol_id, tasks = protocol_tasks(db, grid.protocol)
    except CohortError as exc:
        raise SweepError("protocol", exc.reason) from None
    names = _task_names(db, [tid for tid, _ in tasks])
    check_geometry(grid, [sp for _, sp in tasks], names)
    with db.session() as s, s.begin():
        sw = Sweep(
            name=name or "sweep",
            params={**grid.to_dict(), "protocol_id": protocol_id, "command": command},
            meta={"status": "pending"},
        )
        s.add(sw)
        s.flush()
        for i, pt in enumerate(grid.points()):
            s.add(SweepPoint(sweep_id=sw.id, position=i, params=pt, status="pending", results={}))
        return sw.id


def _set_point(db: Database, point_id: int, **values) -> None:
    with db.session() as s, s.begin():
        row = s.get(SweepPoint, point_id)
        for k, v in values.items():
            setattr(row, k, v)


def analyse_point(
    store: Store, trial_ids: list[int], grid: SweepGrid, seed: int, *, where: tuple[int, int, str] | None = None
) -> dict:
    """Segments → datasets → training → evaluation → figures with intervals, for one cohort's trials;
    `where` = (sweep id, point position, point label): the datasets are named after the sweep and point
    ("sweep 3 point 2 (r 1 mm, own K, novice, seed 1): path") and carry {"sweep": {"id", "point"}}."""
    names: str | dict[str, str] = ""
    meta = None
    if where is not None:
        sid, pos, label = where
        names = {k: f"sweep {sid} point {pos + 1} ({label}): {k}" for k in ("path", "target")}
        meta = {"sweep": {"id": sid, "point": pos + 1}}
    filters = {"trial_ids": trial_ids, "source": "virtual"}
    built = build_datasets(no_progress, store, filters, grid.method, seed=seed, name=names, meta=meta)
    cache: dict = {}
    kinds, model_ids = {}, []
    for d in built["datasets"]:
        mids = train(no_progress, store, d["id"], grid.classifiers, seed=seed, cache=cache)["model_ids"]
        evaluate_models(no_progress, store, mids, cache=cache)
        model_ids += mids
        kinds[d["kind"]] = point_figures(store, d["id"], mids, cache, n_boot=grid.n_boot, boot_seed=grid.boot_seed)
    return {"dataset_ids": [d["id"] for d in built["datasets"]], "model_ids": model_ids, "kinds": kinds}


def run_sweep(
    database_url: str,
    sweep_id: int,
    executor: Executor | None = None,
    workers: int = 1,
    *,
    progress: Callable[[float, str], None] | None = None,
    on_point: Callable[[dict], None] | None = None,
    max_trial_s: float | None = None,
) -> dict:
    """Run every pending point of a stored sweep; `on_point(point)` after each (CLI / job progress).

    Without an executor (or with a SerialExecutor) the points run one after another in this process.  With a
    process pool or a Dask executor every point runs whole where the executor puts it — its cohort simulated
    there, then its analysis chain — so a sweep scales with the workers (as many points at once as workers);
    each writes its rows into the store itself, so a Dask worker must reach the store (`store_probe`).  The
    sweep is marked failed (or interrupted: Ctrl-C, SIGTERM, a cancelled job) on any error."""
    db = Database(database_url)
    with db.session() as s:
        sw = s.get(Sweep, sweep_id)
        if sw is None:
            raise SweepError("sweep", f"no sweep {sweep_id}")
        params = dict(sw.params)
        points = [(p.id, p.position, dict(p.params)) for p in sw_points(s, sweep_id) if p.status != "done"]
        n_all = len(sw_points(s, sweep_id))
    grid = SweepGrid(**{k: v for k, v in params.items() if k in SweepGrid.__dataclass_fields__})
    protocol_id, tasks = protocol_tasks(db, params["protocol_id"])
    names = _task_names(db, [tid for tid, _ in tasks])
    specs = [sp for _, sp in tasks]
    protocols: dict = {}  # (r, K) → protocol, made here first: two points running at once never race for one
    for _, _, pt in points:
        key = (pt["tube_radius"], pt["stiffness"])
        if key not in protocols:
            protocols[key] = _protocol_for(db, sweep_id, specs, names, *key)
    _set_sweep(db, sweep_id, status="running")
    units = [
        dict(
            database_url=database_url,
            sweep_id=sweep_id,
            point_id=pid,
            pos=pos,
            n_all=n_all,
            pt=pt,
            protocol_id=protocols[(pt["tube_radius"], pt["stiffness"])],
            grid=grid.to_dict(),
        )
        for pid, pos, pt in points
    ]
    n_failed, first_error = 0, None
    try:
        for n, point in enumerate(_points(units, executor, progress, max_trial_s)):
            if point["status"] != "done":
                n_failed += 1
                first_error = first_error or f"point {point['position'] + 1}: {point['results'].get('error')}"
            if on_point:
                on_point(point)
            if progress:
                progress((n + 1) / max(1, len(units)), f"{point['label']}: {point['status']}")
    except BaseException as exc:
        status = "interrupted" if isinstance(exc, KeyboardInterrupt | SystemExit) else "failed"
        _fail_sweep(db, sweep_id, f"{type(exc).__name__}: {exc}".splitlines()[0][:500], status)
        raise
    _set_sweep(db, sweep_id, **_outcome(len(units), n_failed, first_error))
    return {"sweep_id": sweep_id, "points": n_all, "failed": n_failed}


def _outcome(n_run: int, n_failed: int, first_error: str | None) -> dict:
    """The sweep's stored status: "failed" when every point run failed, else "done"; `error` says how many
    points failed and why the first did (None when none did)."""
    error = f"{n_failed} of {n_run} point(s) failed; {first_error}" if n_failed else None
    return {"status": "failed" if n_run and n_failed == n_run else "done", "n_failed": n_failed, "error": error}


def _fail_sweep(db: Database, sweep_id: int, error: str, status: str = "failed") -> None:
    """The sweep ends as `status` with `error`, and so does each point it was running."""
    with db.session() as s, s.begin():
        for p in sw_points(s, sweep_id):
            if p.status == "running":
                p.status, p.results = status, {**(p.results or {}), "error": error}
    _set_sweep(db, sweep_id, status=status, error=error)


def _points(units: list[dict], executor: Executor | None, progress, max_trial_s: float | None) -> Iterator[dict]:
    """Each point's outcome: run here one by one (with the cohort's progress), or on the executor as they
    finish."""
    if executor is None or isinstance(executor, SerialExecutor):
        for n, unit in enumerate(units):
            base, span = n / max(1, len(units)), 1 / max(1, len(units))
            yield run_point(**unit, max_trial_s=max_trial_s, progress=_scaled(progress, base, 0.7 * span))
        return
    futures = [executor.submit(run_point, **unit, max_trial_s=max_trial_s) for unit in units]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        for fut in futures:
            fut.cancel()


def _what(pos: int, n_all: int, pt: dict) -> str:
    return f"point {pos + 1}/{n_all} ({point_label(pt['tube_radius'], pt['stiffness'])}, {pt['preset']}, seed {pt['seed']})"


def run_point(
    database_url: str,
    sweep_id: int,
    point_id: int,
    pos: int,
    *,
    n_all: int,
    pt: dict,
    protocol_id: int,
    grid: dict,
    max_trial_s: float | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> dict:
    """One grid point, wherever it runs: its cohort (simulated serially here), then the analysis chain on it;
    the point's row says running, then done or failed (with the reason).  Module-level: a pool or Dask
    worker runs it."""
    db, what = Database(database_url), _what(pos, n_all, pt)
    g = SweepGrid(**grid)
    _set_point(db, point_id, status="running")
    if progress:
        progress(0.0, f"{what}: cohort")
    cohort = run_cohort(
        database_url,
        g.subjects,
        int(pt["seed"]),
        protocol_id,
        workers=1,
        executor=SerialExecutor(),
        name=f"sweep {sweep_id} point {pos + 1}",
        progress=scaled(progress, 0.0, 1.0, prefix=f"{what}: ") if progress else None,
        preset=pt["preset"],
        max_trial_s=max_trial_s,
    )
    _set_point(db, point_id, cohort_id=cohort["cohort_id"])
    with db.session() as s:
        ids = list(s.scalars(select(Trial.id).where(Trial.cohort_id == cohort["cohort_id"]).order_by(Trial.id)))
    if progress:
        progress(1.0, f"{what}: analysis")
    try:
        label = f"{point_label(pt['tube_radius'], pt['stiffness'])}, {pt['preset']}, seed {pt['seed']}"
        where = (sweep_id, pos, label)  # the datasets are named after the sweep and the point
        results = {"trials": len(ids), **analyse_point(db.store, ids, g, int(pt["seed"]), where=where)}
        status = "done"
    except (AnalysisError, ValueError) as exc:  # e.g. a dataset without intentional segments
        results, status = {"trials": len(ids), "error": str(exc)}, "failed"
    results["ran_on"] = {"host": socket.gethostname(), "pid": os.getpid()}  # the worker that ran the point
    _set_point(db, point_id, status=status, results=results)
    return {
        "position": pos,
        "of": n_all,
        "params": pt,
        "status": status,
        "results": results,
        "cohort_id": cohort["cohort_id"],
        "label": what,
    }


def store_probe(database_url: str, sweep_id: int) -> str:
    """Run on a Dask worker before a sweep's points go there: "ok" if it reaches the store holding the
    sweep, else why not (a SQLite file that is not there, another store, a database it cannot open)."""
    from sqlalchemy.engine import make_url

    u = make_url(database_url)
    if u.get_backend_name() == "sqlite" and not (u.database and Path(u.database).is_file()):
        return f"no SQLite file {u.database} on this worker"
    try:
        with Database(database_url).session() as s:
            return "ok" if s.get(Sweep, sweep_id) is not None else f"its store has no sweep {sweep_id} (another store)"
    except Exception as exc:
        return f"cannot open the store: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"


def _scaled(progress, base: float, span: float):
    """A point's progress as a part of the sweep's."""
    if progress is None:
        return None
    return scaled(progress, base, span)


def sw_points(s, sweep_id: int) -> list[SweepPoint]:
    return list(s.scalars(select(SweepPoint).where(SweepPoint.sweep_id == sweep_id).order_by(SweepPoint.position)))


def _set_sweep(db: Database, sweep_id: int, **meta) -> None:
    with db.session() as s, s.begin():
        row = s.get(Sweep, sweep_id)
        if row is None:
            raise SweepError("sweep", f"no sweep {sweep_id} (deleted while it ran)")
        row.meta = {**(row.meta or {}), **meta}


def sweep_job(progress, database_url: str, sweep_id: int, data_dir: str, *, max_trial_s: float | None = None) -> dict:
    """backend/jobs.py job function: run the sweep (trials serially in the job's process) and write its
    report; the message names the point running."""
    from backend.analysis.sweep_report import write_sweep_report

    out = run_sweep(  # marks the sweep failed or interrupted itself
        database_url,
        sweep_id,
        executor=SerialExecutor(),
        progress=scaled(progress, 0.0, 0.95),
        max_trial_s=max_trial_s,
    )
    try:
        files = write_sweep_report(Store(database_url), sweep_id, data_dir)
    except Exception as exc:  # the points are stored; the sweep says why its report is missing
        _set_sweep(Database(database_url), sweep_id, status="failed", error=f"report: {type(exc).__name__}: {exc}")
        raise
    progress(1.0, f"sweep {sweep_id}: {out['points']} points, {out['failed']} failed; report written")
    return {**out, "files": files}
