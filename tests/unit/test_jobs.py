import hashlib
import os
import time

import numpy as np
import pytest
from sqlalchemy import select

from backend.cohorts import cohort_job
from backend.db.engine import Database
from backend.db.models import Protocol, ProtocolTask, Task, Trial
from backend.db.samples import read_trial
from backend.jobs import JobManager
from device.recorder import COL
from tests.unit import jobs_fixtures as fx


def test_job_reports_progress_and_result():
    jm = JobManager()
    job = jm.submit("square", fx.square_with_progress, n=7)
    done = jm.wait(job.id, timeout=60)
    assert done.status == "done" and done.result == 49 and done.progress == 1.0
    jm.shutdown()


def test_failing_job_reports_the_error():
    jm = JobManager()
    job = jm.submit("fail", fx.fail_with, message="no intentional segments in dataset")
    done = jm.wait(job.id, timeout=60)
    assert done.status == "failed" and "no intentional segments" in done.error
    jm.shutdown()


def _group(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group `pgid`, from /proc."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                state, _ppid, pgrp = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[:3]
            except (OSError, ValueError):
                continue
            if int(pgrp) == pgid and state != "Z":
                out.append(int(d))
    return out


def _tiny_store(tmp_path, name: str) -> str:
    url = f"sqlite:///{tmp_path / f'{name}.db'}"
    db = Database(url)
    db.startup()
    with db.session() as s, s.begin():
        path = s.query(Task).filter_by(kind="path").order_by(Task.id).first()
        target = s.query(Task).filter_by(kind="target").order_by(Task.id).offset(4).first()
        p = Protocol(name="tiny")
        p.items = [ProtocolTask(position=0, task_id=path.id), ProtocolTask(position=1, task_id=target.id)]
        s.add(p)
    return url


def _stored(url: str) -> list[tuple[int, str]]:
    db = Database(url)
    with db.session() as s:
        ids = list(s.scalars(select(Trial.id).order_by(Trial.id)))
    out = []
    for tid in ids:
        a, meta = read_trial(db.engine, tid)
        out.append(
            (meta["params"]["task_index"], hashlib.sha256(np.delete(a, COL["t_cpu"], axis=1).tobytes()).hexdigest())
        )
    return out


@pytest.mark.slow
def test_a_cohort_job_runs_its_subjects_in_a_pool_of_its_own_with_the_serial_jobs_trials(tmp_path):
    """Job processes are not daemonic, so a cohort job with workers = 2 simulates in two pool processes
    (members of the job's own process group) and stores exactly the trials a workers = 1 job stores."""
    jm = JobManager()
    try:
        serial_url, pool_url = _tiny_store(tmp_path, "serial"), _tiny_store(tmp_path, "pool")
        kw = dict(subjects=3, seed=5, protocol_id="tiny")
        pool = jm.submit("cohort", cohort_job, database_url=pool_url, workers=2, **kw)
        seen = 0
        while jm.get(pool.id).status in ("queued", "running"):
            proc = jm._procs.get(pool.id)
            if proc is not None and proc.pid:
                seen = max(seen, len(_group(proc.pid)))
            time.sleep(0.05)
        assert jm.get(pool.id).status == "done", jm.get(pool.id).error
        assert jm.get(pool.id).result["workers"] == 2 and seen >= 3  # the job and its two pool workers
        serial = jm.submit("cohort", cohort_job, database_url=serial_url, workers=1, **kw)
        assert jm.wait(serial.id, timeout=600).status == "done"
        assert jm.get(serial.id).result["workers"] == 1
        a, b = _stored(serial_url), _stored(pool_url)
        assert len(a) == 6 and a == b
    finally:
        jm.shutdown()


@pytest.mark.slow
def test_cancelling_a_job_ends_its_pool_workers_too(tmp_path):
    jm = JobManager()
    try:
        url = _tiny_store(tmp_path, "cancel")
        job = jm.submit("cohort", cohort_job, database_url=url, subjects=8, seed=5, protocol_id="tiny", workers=2)
        deadline, group, pgid = time.monotonic() + 120, [], None
        while time.monotonic() < deadline and len(group) < 3:
            proc = jm._procs.get(job.id)
            if proc is not None and proc.pid:
                pgid = proc.pid
                group = _group(pgid)
            time.sleep(0.05)
        assert len(group) >= 3, group  # the job and its two pool workers are running
        assert jm.cancel(job.id) and jm.get(job.id).status == "cancelled"
        deadline = time.monotonic() + 10
        while _group(pgid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _group(pgid) == []  # no orphaned pool worker keeps simulating
    finally:
        jm.shutdown()
