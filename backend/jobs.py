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
child), and cancel / shutdown signal the whole group: the job's pool workers end with it.
"""

from __future__ import annotations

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


@dataclass
class Job:
    id: str
    kind: str
    status: str = "queued"  # queued | running | done | failed | cancelled
    progress: float = 0.0
    message: str = ""
    result: Any = None
    error: str | None = None
    created: float = field(default_factory=time.time)
    finished: float | None = None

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


def _child(queue, job_id: str, fn: Callable, kwargs: dict, memory_mb: int | None = None) -> None:
    def progress(fraction: float, message: str = "") -> None:
        queue.put((job_id, "progress", (float(fraction), str(message))))

    try:
        os.setpgid(0, 0)  # its own process group: cancel ends the job's pool workers too (_end_group)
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

    def __init__(self, max_parallel: int = 1, max_queued: int = 8, memory_mb: int | None = None):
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

    def submit(self, kind: str, fn: Callable, **kwargs) -> Job:
        job = Job(id=uuid.uuid4().hex[:12], kind=kind)
        with self._lock:
            if len(self._pending) >= self.max_queued:
                raise JobQueueFull(
                    f"{len(self._pending)} jobs are already waiting (limit {self.max_queued}); "
                    "wait for one to finish or cancel one"
                )
            self.jobs[job.id] = job
            self._pending.append((job.id, fn, kwargs))
            self._start_pending()
        return job

    def cancel(self, job_id: str) -> bool:
        """Cancel a queued or running job; False if it is unknown or already over."""
        with self._lock:
            job = self.jobs.get(job_id)
            if job is None or job.status not in ("queued", "running"):
                return False
            self._pending = [p for p in self._pending if p[0] != job_id]
            proc = self._procs.get(job_id)
            job.status, job.error, job.finished = "cancelled", "cancelled by the operator", time.time()
        if proc is not None:
            _end_group(proc)
        return True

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

    def _start_pending(self) -> None:
        while self._pending and sum(p.is_alive() for p in self._procs.values()) < self._max:
            job_id, fn, kwargs = self._pending.pop(0)
            proc = _CTX.Process(target=_child, args=(self._queue, job_id, fn, kwargs, self.memory_mb), daemon=False)
            proc.start()
            self._procs[job_id] = proc

    def _drain(self) -> None:
        while not self._stop.is_set():
            try:
                job_id, what, payload = self._queue.get(timeout=0.2)
            except queue.Empty:
                self._reap()
                continue
            job = self.jobs.get(job_id)
            if job is None or job.status == "cancelled":
                continue
            if what == "running":
                job.status = "running"
            elif what == "progress":
                job.progress, job.message = payload
            elif what == "done":
                job.status, job.result, job.progress, job.finished = "done", payload, 1.0, time.time()
            elif what == "failed":
                job.status, job.error, job.finished = "failed", payload, time.time()
            self._reap()

    def _reap(self) -> None:
        with self._lock:
            for job_id, p in list(self._procs.items()):
                if not p.is_alive():
                    p.join(0)
                    del self._procs[job_id]
                    job = self.jobs[job_id]
                    if job.status in ("queued", "running") and self._queue.empty():
                        why = (
                            memory_message(self.memory_mb)
                            if self.memory_mb and p.exitcode in (-6, -9, -11)
                            else f"job process exited with code {p.exitcode}"
                        )
                        job.status, job.error = "failed", why
                        job.finished = time.time()
            self._start_pending()
