"""Background jobs with progress, run in their own process so that a long job (a cohort, a training run,
a report) never blocks the web server or a running trial's servo thread.

A job function is a module-level callable `fn(progress, **kwargs) -> result` (picklable, spawn context);
`progress(fraction: float, message: str = "")` reports back through a queue that a server thread drains.
"""
from __future__ import annotations

import multiprocessing as mp
import queue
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
    status: str = "queued"          # queued | running | done | failed
    progress: float = 0.0
    message: str = ""
    result: Any = None
    error: str | None = None
    created: float = field(default_factory=time.time)
    finished: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def _child(queue, job_id: str, fn: Callable, kwargs: dict) -> None:
    def progress(fraction: float, message: str = "") -> None:
        queue.put((job_id, "progress", (float(fraction), str(message))))

    try:
        queue.put((job_id, "running", None))
        result = fn(progress, **kwargs)
        queue.put((job_id, "done", result))
    except BaseException as exc:  # the parent must learn of every failure
        queue.put((job_id, "failed", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"))


class JobManager:
    """Registry of jobs; at most `max_parallel` child processes at once (others queue)."""

    def __init__(self, max_parallel: int = 1):
        self.jobs: dict[str, Job] = {}
        self._queue = _CTX.Queue()
        self._pending: list[tuple[str, Callable, dict]] = []
        self._procs: dict[str, Any] = {}
        self._max = max_parallel
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="aclab-jobs", daemon=True)
        self._thread.start()

    def submit(self, kind: str, fn: Callable, **kwargs) -> Job:
        job = Job(id=uuid.uuid4().hex[:12], kind=kind)
        with self._lock:
            self.jobs[job.id] = job
            self._pending.append((job.id, fn, kwargs))
            self._start_pending()
        return job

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
        for p in self._procs.values():
            if p.is_alive():
                p.terminate()

    def _start_pending(self) -> None:
        while self._pending and sum(p.is_alive() for p in self._procs.values()) < self._max:
            job_id, fn, kwargs = self._pending.pop(0)
            proc = _CTX.Process(target=_child, args=(self._queue, job_id, fn, kwargs), daemon=True)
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
            if job is None:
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
                        job.status, job.error = "failed", f"job process exited with code {p.exitcode}"
                        job.finished = time.time()
            self._start_pending()
