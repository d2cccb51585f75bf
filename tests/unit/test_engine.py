"""Dask distributed as the cohort engine: a LocalCluster of worker processes on 127.0.0.1 gives the same
trials (same hashes of every simulated channel) as the local executor, in the same order; `aclab simulate
--scheduler` refuses a bad address with a message naming the option."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from backend.cohorts import SerialExecutor
from backend.engine import dask_executor
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.virtual.cohort import simulate_cohort
from tests.support import ROOT
from tests.unit.test_virtual import _hash, _stable

pytestmark = pytest.mark.slow


def _run(executor):
    specs = [DEFAULT_PATH_TASKS[5], DEFAULT_TARGET_TASKS[4]]
    return [(s.code, m["task_index"], _hash(_stable(a))) for s, _, a, m in simulate_cohort(2, 11, specs, executor)]


def test_local_dask_cluster_gives_the_local_executors_trials():
    local = _run(SerialExecutor())
    with dask_executor(workers=2) as ex:
        workers = ex.client.scheduler_info()["workers"]
        assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)  # loopback only
        pids = ex.client.run(os.getpid)  # two worker processes, neither this one
        assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
        distributed = _run(ex)
    assert distributed == local and len(local) == 4


def test_simulate_refuses_a_bad_scheduler_address(tmp_path):
    env = dict(os.environ, ACLAB_DATA_DIR=str(tmp_path))
    env.pop("DATABASE_URL", None)
    r = subprocess.run(
        [sys.executable, "-m", "backend.cli", "simulate", "--subjects", "1", "--scheduler", "http://example"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2 and "--scheduler" in r.stderr
