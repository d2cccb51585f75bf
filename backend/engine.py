"""The engine that runs a cohort's trials: the local process pool, or Dask distributed (issue 18 §2).

`dask_executor(scheduler=None, workers=2)` yields a concurrent.futures executor backed by Dask
(`Client.get_executor()`), which `run_cohort` / device.virtual.cohort.simulate_cohort take like any other:
with `scheduler` ("tcp://HOST:PORT") it connects to a running Dask scheduler; without, it starts a
LocalCluster of `workers` single-threaded worker processes on 127.0.0.1 only (no dashboard).  Each trial is a
pure function of (subject, task, seed), so the engine changes where a trial runs, never its samples.
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager

from backend.limits import max_workers


@contextmanager
def dask_executor(scheduler: str | None = None, workers: int = 2) -> Iterator[Executor]:
    # distributed costs ≈ 0.3 s to import: loaded only when a Dask engine is asked for, not by every
    # `aclab simulate` on the local pool (bench/bench_simulate_e2e.py counts start-up)
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            yield client.get_executor()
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
        yield client.get_executor()
