"""Issue 14, unbounded work: n_states=10^9 was accepted (a job reached 4.2 GB), jobs could not be cancelled
and the queue had no bound (292 jobs queued in 150 s)."""

from __future__ import annotations

import time

import pytest

from backend.jobs import JobManager, JobQueueFull
from tests.hardening import jobfns

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)


def _until(pred, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def test_a_job_past_its_memory_limit_fails_with_a_clear_message():
    jm = JobManager(memory_mb=400)
    try:
        job = jm.submit("hog", jobfns.hog, mb=1500)
        done = jm.wait(job.id, timeout=60)
        assert done.status == "failed"
        assert "memory limit of 400 MiB" in done.error and "ACLAB_JOB_MEMORY_MB" in done.error
        ok = jm.wait(jm.submit("hog", jobfns.hog, mb=50).id, timeout=60)  # a modest job still runs
        assert ok.status == "done" and ok.result == 50 * 2**20
    finally:
        jm.shutdown()


def test_queue_bound_and_cancel_queued_and_running():
    jm = JobManager(max_parallel=1, max_queued=2)
    try:
        running = jm.submit("s", jobfns.sleeper, seconds=60)
        q1 = jm.submit("s", jobfns.sleeper, seconds=0.1)
        q2 = jm.submit("s", jobfns.sleeper, seconds=60)
        with pytest.raises(JobQueueFull):
            jm.submit("s", jobfns.sleeper, seconds=0.1)
        assert jm.cancel(q2.id) and q2.status == "cancelled"
        _until(lambda: running.status == "running")
        proc = jm._procs[running.id]
        assert jm.cancel(running.id) and running.status == "cancelled"
        assert not proc.is_alive()  # the running job's process is gone
        assert not jm.cancel(running.id)  # twice: already over
        assert jm.wait(q1.id, timeout=60).status == "done"  # the next queued job starts
        time.sleep(0.5)
        assert running.status == "cancelled" and q2.status == "cancelled"
    finally:
        jm.shutdown()


def test_huge_hyper_parameters_are_422_naming_the_field(op):
    cases = [
        ({"hmm": {"n_states": 10**9}}, ["body", "params", "hmm", "n_states"]),
        ({"hmm": {"n_restarts": 1000}}, ["body", "params", "hmm", "n_restarts"]),
        ({"stnn": {"n_hidden": 100000}}, ["body", "params", "stnn", "n_hidden"]),
        ({"spnn": {"epochs": 10**7}}, ["body", "params", "spnn", "epochs"]),
        ({"hmm": {"bic_candidates": [3, 5000]}}, ["body", "params", "hmm", "bic_candidates", 1]),
    ]
    for params, loc in cases:
        r = op.post("/api/training", json={"dataset_id": 1, "params": params})
        assert r.status_code == 422, r.text
        assert any(d["loc"][: len(loc)] == loc for d in r.json()["detail"]), (loc, r.json())
    schema = op.get("/openapi.json").json()["components"]["schemas"]
    assert schema["HmmParams"]["properties"]["n_states"]["anyOf"][0]["maximum"] == 30


def test_api_queue_bound_429_and_cancel(op):
    jobs, refused = [], None
    for _ in range(12):
        r = op.post("/api/simulate", json={"subjects": 1, "seed": 1})
        if r.status_code == 429:
            refused = r
            break
        assert r.status_code == 202, r.text
        jobs.append(r.json()["job"])
    assert refused is not None and "limit" in refused.json()["detail"] and refused.headers["retry-after"]
    assert len(jobs) <= 9
    for jid in jobs:
        r = op.post(f"/api/jobs/{jid}/cancel")
        assert r.status_code in (200, 409), r.text
    for jid in jobs:
        assert op.get(f"/api/jobs/{jid}").json()["status"] in ("cancelled", "done")
    assert op.post("/api/jobs/nope/cancel").status_code == 404
    listed = op.get("/api/jobs", params={"kind": "cohort"}).json()
    assert {j["id"] for j in listed} >= set(jobs)  # every job of the burst is listed …
    assert [j["created"] for j in listed] == sorted((j["created"] for j in listed), reverse=True)  # newest first
    assert not any(j["id"] in jobs for j in op.get("/api/jobs", params={"active": True}).json())  # … none active
    assert op.get("/api/jobs", params={"kind": "sweep"}).json() == []
    assert op.get("/api/jobs", params={"limit": 0}).status_code == 422
    assert op.post("/api/simulate", json={"subjects": 1, "seed": 1}).status_code == 202  # room again
    op.post(f"/api/jobs/{op.get('/api/simulate').json()[0]['id']}/cancel")
