"""Virtual cohorts into the store, and the calibration table of any cohort.

`run_cohort` simulates a cohort (device.virtual.cohort.simulate_cohort, parallel over an executor) and
stores every trial like any other (source "virtual", params = model parameters + seed + cohort id) through
the store's bulk writer, in the parent process (one writer; one transaction per subject's trials).
`cohort_job` is the same as a backend/jobs.py job function (progress through the queue).
A cohort is simulated with a population preset (device.virtual.params.PRESETS: novice (default), expert,
easy); the cohort row records the preset and its population parameters, every trial its preset.
The calibration table of a cohort is backend/calibration.py (`aclab calibrate`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor

import numpy as np
from sqlalchemy import func, select

from backend.db.engine import Database
from backend.db.models import Cohort, Protocol, Subject, Task, Trial, TrialSource, TrialStatus
from backend.db.sample_writer import EncodedSamples, encode_samples, write_trials
from backend.db.samples import read_trial
from backend.interrupts import shielded
from backend.limits import MAX_COHORT_SUBJECTS, workers_problem
from device.contract import DEFAULT_PROTOCOL_NAME, T
from device.tasks import TaskSpec
from device.virtual.params import DEFAULT_PRESET, POPULATION_VERSION, PRESETS


class CohortError(ValueError):
    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason


def protocol_tasks(db: Database, protocol: int | str | None) -> tuple[int, list[tuple[int, TaskSpec]]]:
    """(protocol id, [(task id, spec)]) of a protocol given by id or name (default "thesis-default")."""
    with db.session() as s:
        if protocol is None or (isinstance(protocol, str) and not protocol.isdigit()):
            p = s.scalar(select(Protocol).where(Protocol.name == (protocol or DEFAULT_PROTOCOL_NAME)))
        else:
            p = s.get(Protocol, int(protocol))
        if p is None:
            raise CohortError("protocol_id", f"no protocol {protocol!r}")
        tasks = {t.id: t for t in s.scalars(select(Task).where(Task.id.in_(p.task_ids)))}
        out = [(tid, tasks[tid].task_spec) for tid in p.task_ids]
        if not out:
            raise CohortError("protocol_id", f"protocol {p.name!r} has no tasks")
        return p.id, out


def _realtime_fit(samples: np.ndarray) -> tuple[float | None, float | None]:
    if len(samples) < 2:
        return None, None
    step = max(1, len(samples) // 2000)
    m, q = np.polyfit(samples[::step, 0], samples[::step, 1], 1)
    return float(m), float(q)


def store_ready(samples: np.ndarray, meta: dict) -> tuple[EncodedSamples, float | None, float | None]:
    """simulate_cohort's `finish`, run in the worker: the store's encoded chunks and the real-time fit, so
    only the compressed chunks cross to the parent (which inserts them)."""
    m, q = _realtime_fit(samples)
    return encode_samples(samples), m, q


TX_BYTES = 2 << 20  # encoded samples per write transaction (about two 10 s trials)


def _nbytes(enc: EncodedSamples) -> int:
    return sum(len(blob) for _, _, blob in enc.chunks)


def run_cohort(
    database_url: str,
    n_subjects: int = 12,
    seed: int = 1,
    protocol: int | str | None = None,
    *,
    workers: int = 2,
    executor: Executor | None = None,
    name: str | None = None,
    progress: Callable[[float, str], None] | None = None,
    preset: str = DEFAULT_PRESET,
    max_trial_s: float | None = None,
    on_stored: Callable[[int, list[int]], None] | None = None,
) -> dict:
    """Simulate and store a cohort; returns {cohort_id, trials, subjects, protocol_id, seed, preset}.
    `on_stored(cohort_id, trial ids)` is called after each subject's trials are stored (the LSL outlet)."""
    if not isinstance(n_subjects, int) or not 1 <= n_subjects <= MAX_COHORT_SUBJECTS:
        raise CohortError("subjects", f"must be an integer from 1 to {MAX_COHORT_SUBJECTS}")
    if not isinstance(seed, int) or seed < 0:
        raise CohortError("seed", "must be a non-negative integer")
    if preset not in PRESETS:
        raise CohortError("preset", f"must be one of {', '.join(PRESETS)}, got {preset!r}")
    problem = workers_problem(int(workers)) if executor is None else None
    if problem:  # the API and the CLI refuse it first
        raise CohortError("workers", problem)
    db = Database(database_url)
    protocol_id, tasks = protocol_tasks(db, protocol)
    with db.session() as s, s.begin():
        cohort = Cohort(
            name=name or f"virtual cohort seed {seed}",
            params={
                "n_subjects": n_subjects,
                "seed": seed,
                "protocol_id": protocol_id,
                "population_version": POPULATION_VERSION,
                "preset": preset,
                "population": PRESETS[preset].to_dict(),
                "status": "running",
                "max_trial_s": max_trial_s,
            },
        )
        s.add(cohort)
        s.flush()
        cohort_id = cohort.id
        subject_ids = []
        for i in range(n_subjects):
            row = Subject(code=f"C{cohort_id}-V{i + 1:02d}", notes=f"virtual subject {i + 1} of cohort {cohort_id}")
            s.add(row)
            s.flush()
            subject_ids.append(row.id)
    from device.virtual.cohort import simulate_cohort  # lazy: numba, pinocchio, scipy (start-up)

    about = getattr(progress, "about", None)
    if callable(about):  # a job's progress (backend/jobs.py): the job's target
        about(cohort_id=cohort_id)
    total = n_subjects * len(tasks)
    own = executor is None
    # one worker: the trials run in this process, one after another (nothing to ship between processes)
    ex = executor or (SerialExecutor() if int(workers) <= 1 else ProcessPoolExecutor(max_workers=int(workers)))
    pending: list[dict] = []
    trial_ids: list[int] = []
    done = 0
    try:
        for subj, _task, (encoded, m, q), meta in simulate_cohort(
            n_subjects,
            seed,
            [sp for _, sp in tasks],
            ex,
            population=preset,
            max_trial_s=max_trial_s,
            finish=store_ready,
        ):
            j = meta["task_index"]
            params = {
                "model": meta["params"],
                "seed": seed,
                "cohort_id": cohort_id,
                "task_index": j,
                "population_version": POPULATION_VERSION,
                "preset": preset,
                "completed": meta["completed"],
                "wall_time": meta["wall_time"],
                "cpu_time": meta["cpu_time"],
            }
            if "params_at_trial" in meta:  # preset `learning`: the person after practice and fatigue
                params["model_at_trial"] = meta["params_at_trial"]
            if "forward" in meta:
                params["forward"] = meta["forward"]
            if "end_reason" in meta:
                params["end_reason"] = meta["end_reason"]
            pending.append(
                dict(
                    samples=encoded,
                    task_id=tasks[j][0],
                    source=TrialSource.VIRTUAL,
                    status=TrialStatus.COMPLETED if meta["completed"] else TrialStatus.ABORTED,
                    subject_id=subject_ids[subj.index],
                    params=params,
                    cohort_id=cohort_id,
                    m=m,
                    q=q,
                    dt_real=None if m is None else m * T,
                )
            )
            done += 1
            # a transaction per subject, or sooner once it holds TX_BYTES of samples: a write never holds
            # the store's write lock for more than a fraction of a second (bench/bench_write_lock.py)
            if j == len(tasks) - 1 or sum(_nbytes(p["samples"]) for p in pending) >= TX_BYTES:
                with shielded():  # a Ctrl-C or kill waits for the batch to commit or roll back whole
                    new = write_trials(db.engine, pending)
                trial_ids += new
                pending = []
                if on_stored is not None:
                    on_stored(cohort_id, new)
            if progress is not None:
                progress(done / total, f"{done}/{total} trials")
        if pending:
            with shielded():
                new = write_trials(db.engine, pending)
            trial_ids += new
            if on_stored is not None:
                on_stored(cohort_id, new)
    except BaseException as exc:  # never left "running": failed, or interrupted (Ctrl-C, SIGTERM, a cancel)
        status = "interrupted" if isinstance(exc, KeyboardInterrupt | SystemExit) else "failed"
        with shielded():
            stored = _settle(db, cohort_id, status, f"{type(exc).__name__}: {exc}")
        exc.add_note(f"cohort {cohort_id} marked {status} with {stored} trials stored")
        raise
    finally:
        if own:
            ex.shutdown(wait=True, cancel_futures=True)
    with db.session() as s, s.begin():
        c = s.get(Cohort, cohort_id)
        assert c is not None  # made above
        c.params = {**c.params, "status": "done", "n_trials": len(trial_ids)}
    return {
        "cohort_id": cohort_id,
        "trials": len(trial_ids),
        "subjects": n_subjects,
        "protocol_id": protocol_id,
        "seed": seed,
        "preset": preset,
    }


def _settle(db: Database, cohort_id: int, status: str, error: str) -> int | str:
    """Mark a cohort that stopped early, unless something settled it first (a cancelled job's station marks
    it "cancelled"); `n_trials`: the trials it stored (counted in the store: the stop may have come between a
    commit and its bookkeeping).  Returns that count ("?" if the store itself failed)."""
    try:
        with db.session() as s, s.begin():
            n = s.scalar(select(func.count()).select_from(Trial).where(Trial.cohort_id == cohort_id)) or 0
            c = s.get(Cohort, cohort_id)
            if c is not None and (c.params or {}).get("status") == "running":
                c.params = {**c.params, "status": status, "n_trials": n, "error": error.splitlines()[0][:500]}
            return n
    except Exception:  # the store itself failed: the original error is the one to report
        return "?"


class SerialExecutor(Executor):
    """Runs each submitted call at once in this process (a concurrent.futures Executor)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future like any executor
            fut.set_exception(exc)
        return fut


def cohort_job(
    progress,
    database_url: str,
    subjects: int,
    seed: int,
    *,
    protocol_id=None,
    workers: int = 2,
    preset: str = DEFAULT_PRESET,
    max_trial_s: float | None = None,
    lsl: dict | None = None,
) -> dict:
    """backend/jobs.py job function: the subjects run in a process pool of `workers` processes inside the
    job (one after another in the job's process for `workers` = 1); the result says how many ran.  `lsl`
    (ACLAB_LSL=1: backend/runner/lsl_link.py cohort_job) streams every stored trial as it is stored."""
    streamer = _CohortStream(database_url, lsl) if lsl else None
    try:
        out = run_cohort(
            database_url,
            subjects,
            seed,
            protocol_id,
            workers=workers,
            progress=progress,
            preset=preset,
            max_trial_s=max_trial_s,
            on_stored=streamer,
        )
    finally:
        if streamer is not None:
            streamer.close()
    return {**out, "workers": max(1, int(workers))}


class _CohortStream:
    """run_cohort's `on_stored` with ACLAB_LSL: the outlet made when the job starts (a reader can connect
    while the first subject is simulated); each stored trial, read back from the store, pushed to it."""

    def __init__(self, database_url: str, lsl: dict):
        from backend.runner.lsl_outlet import CohortOutlet

        self.url, self.outlet = database_url, CohortOutlet(lsl)

    def __call__(self, cohort_id: int, ids: list[int]) -> None:
        for tid in ids:
            samples, meta = read_trial(self.url, tid)
            trial = {"cohort_id": cohort_id, "subject_code": meta["subject_code"],
                     "kind": meta["task_snapshot"]["kind"], "status": meta["status"]}  # fmt: skip
            self.outlet.push_trial(tid, samples, trial)

    def close(self) -> None:
        self.outlet.close()


def stored_trials(database_url: str, cohort_id: int) -> Iterator[tuple[np.ndarray, dict]]:
    """(samples, meta) of every trial of a stored cohort, in id order."""
    db = Database(database_url)
    with db.session() as s:
        if s.get(Cohort, cohort_id) is None:
            raise CohortError("cohort", f"no cohort {cohort_id}")
        ids = list(s.scalars(select(Trial.id).where(Trial.cohort_id == cohort_id).order_by(Trial.id)))
    for tid in ids:
        samples, meta = read_trial(db.engine, tid)
        yield samples, dict(meta, trial_id=tid)
