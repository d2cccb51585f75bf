"""Background jobs with progress, run in their own process so that a long job (a cohort, a training run,
a report) never blocks the web server or a running trial's servo thread.

A job function is a module-level callable `fn(progress, **kwargs) -> result` (picklable, spawn context);
`progress(fraction: float, message: str = "")` reports back through a queue that a server thread drains.

Bounds (issue 14): at most `max_queued` jobs wait (`submit` raises JobQueueFull → HTTP 429), every job can
be cancelled (`cancel`: a queued one is dropped, a running one's process terminated), and each job
process runs under an address-space limit (`memory_mb`, resource.RLIMIT_AS set in the child before the
job starts) so a runaway job fails with a clear message instead of taking the machine's memory.

Job processes are not daemonic, so a job may run a process pool of its own (a cohort job with `workers`
> 1 simulates its subjects in parallel).  Each job process leads its own process group (os.setpgid in the
child), and cancel / shutdown signal the whole group: the job's pool workers end with it.  A job process
turns SIGTERM into SystemExit, so what it was doing settles (a cohort marks itself interrupted) before the
group is killed.

With a `store` (backend/job_store.py; the server always gives one) every job is a row of the lab's store as
well: any station lists, follows and cancels it (`info`, `listing`, `cancel_anywhere`), and a restart leaves
it `interrupted`, not forgotten.  Without one (unit tests), jobs live in this process's memory only.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

_CTX = mp.get_context("spawn")
LOG = logging.getLogger("aclab.jobs")


@dataclass
class Job:
    id: str
    kind: str
    status: str = "queued"  # queued | running | done | failed | cancelled (| interrupted, in the store)
    progress: float = 0.0
    message: str = ""
    result: Any = None
    error: str | None = None
    created: float = field(default_factory=time.time)
    finished: float | None = None
    target: dict = field(default_factory=dict)  # what it works on (backend/job_store.py target_of)
    station: str = ""
    owner: str = ""
    cancel_requested: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


class JobQueueFull(RuntimeError):
    """Too many jobs waiting: the API answers 429."""


def memory_message(memory_mb: int) -> str:
    return (
        f"MemoryError: the job exceeded its memory limit of {memory_mb} MiB (ACLAB_JOB_MEMORY_MB); "
        "choose smaller hyper-parameters or a smaller dataset"
    )


def _limit_memory(memory_mb: int | None) -> None:
    if memory_mb:
        import resource

        limit = int(memory_mb) * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


class JobProgress:
    """The `progress` a job function gets: `progress(fraction, message)`; `progress.about(**ids)` adds to what
    the job works on (e.g. the cohort it created), so a station that finds the job interrupted can settle it."""

    def __init__(self, queue, job_id: str):
        self.queue, self.job_id = queue, job_id

    def __call__(self, fraction: float, message: str = "") -> None:
        self.queue.put((self.job_id, "progress", (float(fraction), str(message))))

    def about(self, **target) -> None:
        self.queue.put((self.job_id, "about", dict(target)))


def _terminated(signum, _frame) -> None:
    raise SystemExit(f"the job was stopped (signal {signum})")


def _end_with_parent(parent: int, period: float = 1.0) -> None:
    """A job outlives no server: when the parent is gone (killed: the job was re-parented), end the group."""
    while True:
        time.sleep(period)
        if os.getppid() != parent:
            os.killpg(os.getpgid(0), signal.SIGTERM)
            return


def _child(queue, job_id: str, fn: Callable, kwargs: dict, memory_mb: int | None = None, parent: int = 0) -> None:
    progress = JobProgress(queue, job_id)
    try:
        os.setpgid(0, 0)  # its own process group: cancel ends the job's pool workers too (_end_group)
        signal.signal(signal.SIGTERM, _terminated)  # unwinds: `finally` and `except` blocks of the job run
        if parent:
            threading.Thread(target=_end_with_parent, args=(parent,), daemon=True).start()
        _limit_memory(memory_mb)
        queue.put((job_id, "running", None))
        result = fn(progress, **kwargs)
        queue.put((job_id, "done", result))
    except MemoryError:
        queue.put((job_id, "failed", memory_message(memory_mb or 0)))
    except BaseException as exc:  # the parent must learn of every failure
        queue.put((job_id, "failed", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"))


def _end_group(proc, grace: float = 5.0) -> None:
    """Terminate a job process and every process of its group (SIGTERM, then SIGKILL after `grace` s)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        if proc.pid is None:
            return
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):  # the group is gone (or not ours yet: the child only
            if proc.is_alive():  # just started): signal the process itself
                (proc.terminate if sig == signal.SIGTERM else proc.kill)()
        proc.join(grace)
        if not proc.is_alive():
            try:  # pool workers of a job that already ended
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            return


class JobManager:
    """Registry of jobs; at most `max_parallel` child processes at once (up to `max_queued` others wait)."""

    def __init__(self, max_parallel: int = 1, max_queued: int = 8, memory_mb: int | None = None, store=None):
        self.store = store  # backend.job_store.JobStore or None
        self.station = store.station if store is not None else ""
        self.owner = store.owner if store is not None else ""
        if store is not None:
            store.startup()  # this station's jobs of a previous process: interrupted
        self._dirty: set[str] = set()
        self._clock = {"flush": 0.0, "tick": 0.0, "reap": 0.0}
        self.jobs: dict[str, Job] = {}
        self._queue = _CTX.Queue()
        self._pending: list[tuple[str, Callable, dict]] = []
        self._procs: dict[str, Any] = {}
        self._max = max_parallel
        self.max_queued = int(max_queued)
        self.memory_mb = memory_mb
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="aclab-jobs", daemon=True)
        self._thread.start()

    def submit(self, kind: str, fn: Callable, /, about: dict | None = None, **kwargs) -> Job:
        """Queue `fn(progress, **kwargs)`; `about`: what it works on (default: from kwargs, no URL or path)."""
        from backend.job_store import target_of

        job = Job(id=uuid.uuid4().hex[:12], kind=kind, station=self.station, owner=self.owner)
        job.target = target_of(kwargs) if about is None else dict(about)
        with self._lock:
            if len(self._pending) >= self.max_queued:
                raise JobQueueFull(
                    f"{len(self._pending)} jobs are already waiting (limit {self.max_queued}); "
                    "wait for one to finish or cancel one"
                )
            if self.store is not None:  # in the store before its process can report anything
                job.created = self.store.insert(job.id, kind, job.target)
            self.jobs[job.id] = job
            self._pending.append((job.id, fn, kwargs))
            self._start_pending()
        return job

    def cancel(self, job_id: str, by: str | None = None) -> bool:
        """Cancel a queued or running job of this process (`by`: the station that asked); False if it is
        unknown here or already over."""
        with self._lock:
            job = self.jobs.get(job_id)
            if job is None or job.status not in ("queued", "running"):
                return False
            self._pending = [p for p in self._pending if p[0] != job_id]
            proc = self._procs.get(job_id)
            job.status, job.finished = "cancelled", time.time()
            job.error = "cancelled by the operator" + (f" at station {by}" if by and by != self.station else "")
        self._flush(job_id)
        if proc is not None:
            _end_group(proc)
        return True

    # ------------------------------------------------------------------ the lab's view (any station's jobs)
    def info(self, job_id: str) -> dict | None:
        """A job of any station: this process's own from its memory (the freshest: the store gets progress
        at most every FLUSH_S, later while the store is busy), any other from the store."""
        job = self.jobs.get(job_id)
        if job is not None or self.store is None:
            return None if job is None else job.to_dict()
        return self.store.get(job_id)

    def listing(
        self, kind: str | None = None, active: bool = False, limit: int = 50, offset: int = 0
    ) -> tuple[list[dict], int]:
        """(`limit` jobs from `offset`, newest first, and how many there are in all) of every station (store,
        paged in SQL; this process's own from memory) or, without a store, of this process."""
        if self.store is not None:
            rows = self.store.list(kind, active, limit, offset)
            mine = {r["id"]: self.jobs[r["id"]].to_dict() for r in rows if r["id"] in self.jobs}
            listed = [
                mine.get(r["id"], r)
                for r in rows
                if not active or r["id"] not in mine or mine[r["id"]]["status"] in ("queued", "running")
            ]
            return listed, self.store.count(kind, active)
        rows = [
            j.to_dict()
            for j in list(self.jobs.values())
            if (kind is None or j.kind == kind) and (not active or j.status in ("queued", "running"))
        ]
        rows.sort(key=lambda j: (-j["created"], j["id"]))  # as the store orders them
        return rows[offset : offset + limit], len(rows)

    def cancel_anywhere(self, job_id: str, wait_s: float = 10.0) -> tuple[str, dict | None]:
        """Cancel a job of any station: ("unknown" | "over" | "cancelled" | "requested", the job).  Another
        station's job is cancelled by its owner, which reads the request within a heartbeat; this waits up to
        `wait_s` for it ("requested": not confirmed yet); a job whose station is gone is cancelled at once."""
        if self.cancel(job_id, by=self.station):
            return "cancelled", self.info(job_id)
        row = self.info(job_id)
        if row is None:
            return "unknown", None
        if row["status"] not in ("queued", "running") or self.store is None or row["owner"] == self.owner:
            return "over", row
        row = self.store.request_cancel(job_id, by=self.station)
        deadline = time.monotonic() + wait_s
        while row is not None and row["status"] in ("queued", "running") and time.monotonic() < deadline:
            time.sleep(0.1)
            row = self.store.get(job_id)
        return ("requested" if row and row["status"] in ("queued", "running") else "cancelled"), row

    def get(self, job_id: str) -> Job | None:
        return self.jobs.get(job_id)

    def wait(self, job_id: str, timeout: float = 600.0) -> Job:
        deadline = time.monotonic() + timeout
        while self.jobs[job_id].status in ("queued", "running"):
            if time.monotonic() > deadline:
                raise TimeoutError(job_id)
            time.sleep(0.05)
        return self.jobs[job_id]

    def shutdown(self) -> None:
        self._stop.set()
        with self._lock:
            procs = list(self._procs.values())
        for p in procs:
            _end_group(p, grace=2.0)
        self._thread.join(timeout=5)
        with self._lock:
            stopped = [j for j in self.jobs.values() if j.status in ("queued", "running")]
            for job in stopped:  # the server stops: its jobs end with it, and say so
                job.status, job.finished = "interrupted", time.time()
                job.error = f"station {self.station or 'this server'} stopped while the job ran"
        for job in stopped:
            self._flush(job.id)

    def _start_pending(self) -> None:
        while self._pending and sum(p.is_alive() for p in self._procs.values()) < self._max:
            job_id, fn, kwargs = self._pending.pop(0)
            proc = _CTX.Process(
                target=_child, args=(self._queue, job_id, fn, kwargs, self.memory_mb, os.getpid()), daemon=False
            )
            proc.start()
            self._procs[job_id] = proc

    def _drain(self) -> None:
        while not self._stop.is_set():
            try:
                job_id, what, payload = self._queue.get(timeout=0.2)
            except queue.Empty:
                self._reap()
                self._maintain()
                continue
            if self._stop.is_set():  # shutting down: what the ending jobs still say is not their end
                break
            job = self.jobs.get(job_id)
            if job is None or job.status == "cancelled":
                continue
            if what == "running":
                job.status = "running"
            elif what == "progress":
                job.progress, job.message = payload
            elif what == "about":
                job.target = {**job.target, **payload}
            elif what == "done":
                job.status, job.result, job.progress, job.finished = "done", payload, 1.0, time.time()
            elif what == "failed":
                job.status, job.error, job.finished = "failed", payload, time.time()
            if what == "progress":
                self._dirty.add(job_id)
            else:  # a change of state reaches the store at once
                self._flush(job_id)
            self._reap()
            self._maintain()

    def _reap(self) -> None:
        with self._lock:
            for job_id, p in list(self._procs.items()):
                if not p.is_alive():
                    p.join(0)
                    del self._procs[job_id]
                    job = self.jobs[job_id]
                    if job.status in ("queued", "running") and self._queue.empty() and not self._stop.is_set():
                        why = (
                            memory_message(self.memory_mb)
                            if self.memory_mb and p.exitcode in (-6, -9, -11)
                            else f"job process exited with code {p.exitcode}"
                        )
                        job.status, job.error = "failed", why
                        job.finished = time.time()
                        self._dirty.add(job_id)
            self._start_pending()

    # ------------------------------------------------------------------ the store (backend/job_store.py)
    def _flush(self, job_id: str) -> None:
        """Write this process's state of a job to the store (kept dirty, retried, if the store fails)."""
        job = self.jobs.get(job_id)
        if self.store is None or job is None:
            return
        try:
            self.store.write(
                job_id,
                status=job.status,
                progress=job.progress,
                message=job.message,
                result=job.result,
                error=job.error,
                target=job.target,
            )
            self._dirty.discard(job_id)
        except Exception as exc:  # the store is busy or gone: the job goes on, the row catches up later
            self._dirty.add(job_id)
            LOG.warning("job %s not written to the store yet: %s", job_id, exc)

    def _maintain(self) -> None:
        """From the drain thread: flush progress, renew heartbeats and act on other stations' cancel
        requests, and interrupt dead stations' jobs — each at its own period."""
        if self.store is None:
            return
        from backend import job_store as js

        now = time.monotonic()
        try:
            if self._dirty and now - self._clock["flush"] >= js.FLUSH_S:
                self._clock["flush"] = now
                for job_id in list(self._dirty):
                    self._flush(job_id)
            active = any(j.status in ("queued", "running") for j in list(self.jobs.values()))
            if active and now - self._clock["tick"] >= js.HEARTBEAT_S:
                self._clock["tick"] = now
                for job_id, by in self.store.tick():  # another station asked: cancel here (not on this thread)
                    threading.Thread(target=self.cancel, args=(job_id, by), daemon=True).start()
            if now - self._clock["reap"] >= js.REAP_S:
                self._clock["reap"] = now
                self.store.reap()
        except Exception as exc:
            LOG.warning("the store did not answer the job manager: %s", exc)
