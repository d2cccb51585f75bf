"""Dask that never hangs (issue 29 §3), with a real Dask scheduler and real workers on 127.0.0.1.

`aclab simulate --scheduler` whose workers are all killed mid-cohort (nannies too: nothing restarts them)
stops within its --worker-timeout with a message saying no worker is left, and the cohort row is `failed`
with the trials it stored; a worker running other aclab code (a copy of the sources with one file changed,
first on its PYTHONPATH — what a station with an older checkout is) is refused before anything runs.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from sqlalchemy import func, select

from backend.db.engine import Database
from backend.db.models import Cohort, Trial
from backend.engine import version_mismatches
from tests.support import ROOT, free_port
from tests.unit.test_jobs import _tiny_store

pytestmark = pytest.mark.slow
DASK = str(Path(sys.executable).parent / "dask")


@contextmanager
def _cluster(tmp_path, n_workers: int, pythonpath: str | None = None):
    """A scheduler and `n_workers` single-threaded workers (one nanny process), each in its own session."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "wb")
    common = dict(stdout=log, stderr=subprocess.STDOUT, start_new_session=True, cwd=tmp_path)
    sched = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **common
    )
    env = {**os.environ, **({"PYTHONPATH": pythonpath} if pythonpath else {})}
    workers = subprocess.Popen(
        [DASK, "worker", address, "--nworkers", str(n_workers), "--nthreads", "1", "--no-dashboard"],
        env=env,
        **common,
    )
    try:
        from distributed import Client

        with Client(address, timeout="120s") as c:
            c.wait_for_workers(n_workers, timeout=180)
        yield address, workers
    finally:
        for p in (workers, sched):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)
        log.close()


def _simulate(url: str, data: Path, *args: str) -> subprocess.Popen:
    env = {**os.environ, "DATABASE_URL": url, "ACLAB_DATA_DIR": str(data)}
    return subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "simulate", "--protocol", "tiny", *args],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _trials(url: str) -> int:
    with Database(url).session() as s:
        return s.scalar(select(func.count()).select_from(Trial))


def test_every_worker_killed_is_a_clear_error_within_the_timeout_and_a_failed_cohort(tmp_path):
    url = _tiny_store(tmp_path, "dask")
    with _cluster(tmp_path, 2) as (address, workers):
        proc = _simulate(url, tmp_path, "--subjects", "40", "--scheduler", address, "--worker-timeout", "5")
        deadline = time.monotonic() + 240
        while _trials(url) < 2:  # the cohort is under way on the workers
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.2)
        os.killpg(workers.pid, signal.SIGKILL)  # every worker and its nanny
        t0 = time.monotonic()
        try:
            out, err = proc.communicate(timeout=5 + 60)  # the timeout, and a margin for a loaded machine
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail("aclab simulate hung after every Dask worker was killed")
    waited = time.monotonic() - t0
    assert proc.returncode == 1, (out, err)
    assert f"no Dask worker on {address} for 5 s" in err and "tasks waiting" in err, err
    assert waited >= 4, waited  # it did wait for a worker to come back first
    with Database(url).session() as s:
        (cohort,) = s.scalars(select(Cohort)).all()
        stored = s.scalar(select(func.count()).select_from(Trial).where(Trial.cohort_id == cohort.id))
    assert cohort.params["status"] == "failed" and "NoWorkers" in cohort.params["error"]
    assert cohort.params["n_trials"] == stored < 80  # what it stored before the workers died is kept
    assert f"cohort {cohort.id} marked failed with {stored} trials stored" in err


def test_a_worker_running_other_aclab_code_is_refused_before_anything_runs(tmp_path):
    code = tmp_path / "other-checkout"
    for pkg in ("device", "models", "backend"):
        shutil.copytree(ROOT / pkg, code / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    changed = code / "device" / "virtual" / "cohort.py"
    changed.write_text(changed.read_text() + "\n# a station's older checkout\n")
    url = _tiny_store(tmp_path, "mismatch")
    with _cluster(tmp_path, 1, pythonpath=str(code)) as (address, _):
        proc = _simulate(url, tmp_path, "--subjects", "2", "--scheduler", address)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, (out, err)
    assert "the Dask workers differ from this process" in err and "other aclab code (fingerprint" in err, err
    assert "worker tcp://127.0.0.1:" in err
    with Database(url).session() as s:
        assert s.scalar(select(func.count()).select_from(Cohort)) == 0  # refused before a cohort was made


def test_version_differences_are_named_per_worker_and_package():
    """The comparison on the versions Dask reports (the shape of Client.get_versions): equal → none; each
    differing package, Python and code fingerprint named with both values."""
    from distributed.versions import get_versions

    from backend.engine import checked_packages, code_fingerprint

    here = get_versions(checked_packages())
    same = {"client": here, "workers": {"tcp://w1": here}}
    assert version_mismatches(same, {"tcp://w1": code_fingerprint()}) == []
    other = {"host": {**here["host"], "python": "3.12.1.final.0"}, "packages": {**here["packages"], "numpy": "1.0"}}
    found = version_mismatches(
        {"client": here, "workers": {"tcp://w1": here, "tcp://w2": other}},
        {"tcp://w1": code_fingerprint(), "tcp://w2": "0" * 64},
    )
    assert len(found) == 3 and all(f.startswith("worker tcp://w2:") for f in found), found
    assert any("numpy" in f and "1.0 there" in f for f in found) and any("Python" in f for f in found)


def test_an_interrupted_simulate_marks_its_cohort_interrupted(tmp_path):
    """SIGTERM (as `kill`, or Ctrl-C's SIGINT) mid-cohort: exit 130, the cohort row interrupted with the trials
    it stored, never left running."""
    url = _tiny_store(tmp_path, "interrupt")
    proc = _simulate(url, tmp_path, "--subjects", "40", "--workers", "1")
    deadline = time.monotonic() + 240
    while _trials(url) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err, (out, err)
    with Database(url).session() as s:
        (cohort,) = s.scalars(select(Cohort)).all()
        stored = s.scalar(select(func.count()).select_from(Trial).where(Trial.cohort_id == cohort.id))
    assert cohort.params["status"] == "interrupted" and cohort.params["n_trials"] == stored >= 2, (cohort.params, err)
    assert f"cohort {cohort.id} marked interrupted with {stored} trials stored" in err
