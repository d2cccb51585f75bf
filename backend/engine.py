"""The engine that runs a cohort's trials or a sweep's points: the local process pool, or Dask distributed.

`dask_executor(scheduler=None, workers=2, worker_timeout=30)` yields a concurrent.futures executor backed by
Dask, which `run_cohort` / `run_sweep` take like any other: with `scheduler` ("tcp://HOST:PORT") it connects
to a running Dask scheduler; without, it starts a LocalCluster of `workers` single-threaded worker processes
on 127.0.0.1 only (no dashboard).  Each trial is a pure function of (subject, task, seed), so the engine
changes where a trial runs, never its samples.

It never hangs (issue 29 §3): a watch thread asks the scheduler for its workers every second; with none for
`worker_timeout` s (none ever came, every one left, or the scheduler itself stopped answering) every pending
task fails with NoWorkers, a message saying so, and the caller marks its cohort or sweep failed.  Before any
task runs, every worker's versions are compared with this process's (`check_workers`): Python, Dask's own
packages and aclab's pinned dependencies (Client.get_versions; its `check=True` only warns) and a fingerprint
of aclab's own code (`code_fingerprint`, a hash of the device/, models/ and backend/ sources), because a
worker running other code would compute other trials.  A mismatch refuses the run (WorkerMismatch), naming
the worker and what differs; a worker that joins later is checked by each task it runs.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import hashlib
import importlib.metadata
import re
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager
from pathlib import Path

from backend.limits import max_workers

DASK_PACKAGES = ("dask", "distributed", "cloudpickle", "msgpack", "tornado", "toolz")


class DaskEngineError(RuntimeError):
    """The Dask engine cannot run the work: no worker, or workers that differ from this process."""


class NoWorkers(DaskEngineError):
    pass


class WorkerMismatch(DaskEngineError):
    pass


@functools.cache
def code_fingerprint() -> str:
    """sha256 over aclab's Python sources (device/, models/, backend/: relative path and bytes of each)."""
    import backend
    import device
    import models

    h = hashlib.sha256()
    for pkg in (device, models, backend):
        root = Path(str(pkg.__file__)).resolve().parent
        for path in sorted(root.rglob("*.py")):
            h.update(f"{pkg.__name__}/{path.relative_to(root).as_posix()}\0".encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def checked_packages() -> list[str]:
    """Dask's own packages and aclab's pinned runtime dependencies (its requirements without a marker: the
    `test` extra's carry one)."""
    try:
        reqs = importlib.metadata.requires("aclab") or []
    except importlib.metadata.PackageNotFoundError:
        reqs = []
    names = [m.group(0) for r in reqs if ";" not in r and (m := re.match(r"[A-Za-z0-9._-]+", r))]
    return sorted({*DASK_PACKAGES, *names})


def _with_fingerprint(expected: str, fn, *args, **kwargs):
    """Run on a worker: refuse if its aclab code is not the submitter's (a worker that joined late)."""
    mine = code_fingerprint()
    if mine != expected:
        raise WorkerMismatch(f"a worker runs other aclab code (fingerprint {mine[:12]}, expected {expected[:12]})")
    return fn(*args, **kwargs)


def version_mismatches(versions: dict, fingerprints: dict[str, str]) -> list[str]:
    """Every difference between a worker and this process (client): "worker W: numpy 2.4.6 here, 2.3.0 there"."""
    here = versions["client"]["packages"]
    python = versions["client"]["host"]["python"]
    out = []
    for addr, info in sorted(versions["workers"].items()):
        if info["host"]["python"] != python:
            out.append(f"worker {addr}: Python {python} here, {info['host']['python']} there")
        for pkg in checked_packages():
            if here.get(pkg) != info["packages"].get(pkg):
                out.append(f"worker {addr}: {pkg} {here.get(pkg)} here, {info['packages'].get(pkg) or 'missing'} there")
        theirs = fingerprints.get(addr)
        if theirs != code_fingerprint():
            out.append(
                f"worker {addr}: other aclab code (fingerprint {str(theirs)[:12]}, here {code_fingerprint()[:12]})"
            )
    return out


def check_workers(client) -> None:
    """WorkerMismatch naming every difference between the workers and this process."""
    versions = client.get_versions(packages=checked_packages())
    problems = version_mismatches(versions, client.run(code_fingerprint))
    if problems:
        raise WorkerMismatch(
            "the Dask workers differ from this process, so their trials would differ too: "
            + "; ".join(problems)
            + ". Install the same aclab (same commit, `make setup`) on every worker."
        )


class DaskEngine(Executor):
    """A concurrent.futures executor on a Dask client whose tasks fail with NoWorkers instead of waiting
    forever when no worker is left for `worker_timeout` s."""

    def __init__(self, client, address: str, worker_timeout: float = 30.0, poll_s: float = 1.0):
        self.client, self.address, self.worker_timeout, self.poll_s = client, address, worker_timeout, poll_s
        self._inner = client.get_executor()
        self._pending: dict[cf.Future, cf.Future] = {}  # ours → Dask's
        self._lock = threading.Lock()
        self._error: DaskEngineError | None = None
        self._stop = threading.Event()
        self._watch = threading.Thread(target=self._watch_workers, name="aclab-dask-watch", daemon=True)
        self._watch.start()

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        if self._error is not None:
            raise self._error
        inner = self._inner.submit(_with_fingerprint, code_fingerprint(), fn, *args, **kwargs)
        outer: cf.Future = cf.Future()
        with self._lock:
            self._pending[outer] = inner
        inner.add_done_callback(functools.partial(self._copy, outer))
        return outer

    def _copy(self, outer: cf.Future, inner: cf.Future) -> None:
        with self._lock:
            self._pending.pop(outer, None)
        try:
            if inner.cancelled():
                outer.set_exception(self._error or cf.CancelledError("the Dask task was cancelled"))
            elif inner.exception() is not None:
                outer.set_exception(inner.exception())
            else:
                outer.set_result(inner.result())
        except cf.InvalidStateError:  # already failed by the watch thread
            pass

    def workers(self) -> int:
        """Workers the scheduler has now (0 if it does not answer within 5 s)."""
        try:
            info = self.client.sync(self.client.scheduler.identity, n_workers=-1, callback_timeout=5)
            return len(info.get("workers", {}))
        except Exception:
            return 0

    def _watch_workers(self) -> None:
        since = None
        while not self._stop.wait(self.poll_s):
            if self.workers() > 0:
                since = None
                continue
            since = since if since is not None else time.monotonic()
            if time.monotonic() - since >= self.worker_timeout:
                with self._lock:
                    n = len(self._pending)
                self.fail(
                    NoWorkers(
                        f"no Dask worker on {self.address} for {self.worker_timeout:g} s "
                        f"({n} task{'s' if n != 1 else ''} waiting): every worker left or none came, or the "
                        f"scheduler stopped answering; start workers (`dask worker {self.address}`) or run "
                        "without --scheduler"
                    )
                )
                return

    def fail(self, error: DaskEngineError) -> None:
        """Fail every pending task with `error` (and cancel its Dask task)."""
        self._error = error
        with self._lock:
            pending = list(self._pending.items())
            self._pending.clear()
        for outer, inner in pending:
            try:
                outer.set_exception(error)
            except cf.InvalidStateError:
                pass
            inner.cancel()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._stop.set()
        if cancel_futures:
            with self._lock:
                for inner in self._pending.values():
                    inner.cancel()
        self._inner.shutdown(wait=wait and self._error is None)


@contextmanager
def dask_executor(scheduler: str | None = None, workers: int = 2, worker_timeout: float = 30.0) -> Iterator[Executor]:
    """A DaskEngine on `scheduler` (or a new LocalCluster of `workers` processes), its workers checked."""
    # distributed costs ≈ 0.3 s to import: loaded only when a Dask engine is asked for, not by every
    # `aclab simulate` on the local pool (bench/bench_simulate_e2e.py counts start-up)
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            yield from _running(client, scheduler, worker_timeout)
        return
    with (
        LocalCluster(
            n_workers=max(1, min(int(workers), max_workers())),  # never more than the CPUs (backend/limits.py)
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield from _running(client, cluster.scheduler_address, worker_timeout)


def _running(client, address: str, worker_timeout: float) -> Iterator[DaskEngine]:
    try:
        client.wait_for_workers(1, timeout=worker_timeout)
    except (TimeoutError, OSError):
        raise NoWorkers(
            f"no Dask worker on {address} after {worker_timeout:g} s: start workers (`dask worker {address}`) "
            "or run without --scheduler"
        ) from None
    check_workers(client)
    engine = DaskEngine(client, address, worker_timeout)
    try:
        yield engine
    finally:
        engine.shutdown(wait=False, cancel_futures=True)
