"""Jobs and reports belong to the lab, not the station (issue 29 §2), on real servers.

PostgreSQL, two stations A and B on one database (each its own data folder, so they share only the store):
a cohort job started at A is listed, followed and cancelled from B — A ends the job's whole process group and
the cohort row says cancelled; a queued sweep job of A is cancelled from B too; a report built at A is
downloaded at B in every format, byte for byte A's; a station killed mid-job (kill -9, never restarted) has
its job shown `interrupted` at A once its heartbeat is older than the lease, with the job's processes gone.
SQLite, one station: killed mid-job and restarted, it lists the job `interrupted` at once, and so does a
station stopped gracefully.  Neither station's log nor any answer holds the database password.
"""

from __future__ import annotations

import io
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from contextlib import ExitStack

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import Cohort, Trial
from backend.job_store import LEASE_S, REAP_S
from tests.api.test_analysis import wait_job, write_synthetic_store
from tests.support import OPERATOR_PASSWORD, ROOT, live_server, operator_client, start_together

pytestmark = pytest.mark.slow
RUNS_TRIALS = False
SECRET = "db-Pa55word-kept-out-of-logs"


def _init(url: str, data_dir) -> None:
    env = {**os.environ, "ACLAB_DATA_DIR": str(data_dir), "ACLAB_OPERATOR_PASSWORD": OPERATOR_PASSWORD}
    subprocess.run(
        [sys.executable, "-m", "backend.cli", "init-db"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        env={**env, "DATABASE_URL": url},
    )


def _protocol(c, name: str) -> int:
    tasks = c.get("/api/tasks").json()
    r = c.post("/api/protocols", json={"name": name, "task_ids": [next(t for t in tasks if t["kind"] == "path")["id"]]})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def _until(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _procs() -> dict[int, tuple[int, int, str]]:
    """pid → (parent pid, process group, state) of every process, from /proc."""
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                state, ppid, pgrp = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[:3]
            except (OSError, ValueError):
                continue
            out[int(d)] = (int(ppid), int(pgrp), state)
    return out


def _job_processes(server) -> set[int]:
    """The server's job processes and their pool workers: every descendant in a group a descendant leads
    (each job process leads its own group, backend/jobs.py)."""
    table, found, todo = _procs(), set(), [server.pid]
    while todo:
        parent = todo.pop()
        kids = [pid for pid, (ppid, _, _) in table.items() if ppid == parent]
        found.update(kids)
        todo += kids
    leaders = {pid for pid in found if table[pid][1] == pid}
    return {pid for pid in found if table[pid][1] in leaders}


def _alive(pids) -> set[int]:
    table = _procs()
    return {p for p in pids if p in table and table[p][2] != "Z"}


def _cohort_status(url: str, cohort_id: int) -> str:
    with Session(get_engine(url)) as s:
        return s.get(Cohort, cohort_id).params["status"]


@pytest.fixture(scope="module")
def lab(pg, tmp_path_factory):
    url = pg.new_database("labjobs").replace("aclab@", f"aclab:{SECRET}@")  # trust auth: any password works
    a_dir, b_dir = tmp_path_factory.mktemp("station-a"), tmp_path_factory.mktemp("station-b")
    _init(url, a_dir)
    with ExitStack() as stack:
        a, b = start_together(
            stack,
            live_server(a_dir, extra_env={"DATABASE_URL": url, "ACLAB_STATION": "A"}, wait_servo=False),
            live_server(b_dir, extra_env={"DATABASE_URL": url, "ACLAB_STATION": "B"}, wait_servo=False),
        )
        ca, cb = stack.enter_context(operator_client(a.base_url)), stack.enter_context(operator_client(b.base_url))
        yield url, (a, ca), (b, cb)
    for d in (a_dir, b_dir):  # the servers' whole logs, after they stopped
        assert SECRET not in (d / "server.log").read_text(errors="replace")


def test_a_job_of_station_a_is_listed_followed_and_cancelled_from_b(lab):
    url, (a, ca), (_b, cb) = lab
    before = _job_processes(a)
    pid = _protocol(ca, "lab-jobs-a")
    r = ca.post("/api/simulate", json={"subjects": 200, "seed": 3, "protocol_id": pid, "workers": 2})
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    sweep = ca.post("/api/sweeps", json={"preset": ["novice"], "seeds": [1], "subjects": 2, "protocol_id": pid})
    assert sweep.status_code == 202, sweep.text  # queued behind the cohort (one job at a time per station)
    listed = {j["id"]: j for j in cb.get("/api/jobs").json()}
    assert (
        listed[job]["station"] == "A" and listed[job]["kind"] == "cohort" and listed[job]["target"]["subjects"] == 200
    )
    assert "database_url" not in listed[job]["target"] and SECRET not in str(listed)
    assert cb.get(f"/api/simulate/{job}").json()["id"] == job and job in [
        j["id"] for j in cb.get("/api/simulate").json()
    ]
    seen = _until(lambda: (j := cb.get(f"/api/jobs/{job}").json())["progress"] > 0 and j, 240, "progress seen at B")
    assert seen["status"] == "running" and "trials" in seen["message"]
    cohort_id = seen["target"]["cohort_id"]  # the job said which cohort it works on
    procs = _until(lambda: _job_processes(a) - before, 30, "the cohort job and its two pool workers at A")
    assert len(procs) >= 3, procs
    sj = sweep.json()["job"]
    assert cb.get(f"/api/sweeps/jobs/{sj}").json()["status"] == "queued"
    r = cb.post(f"/api/jobs/{sj}/cancel")  # queued at A: A drops it
    assert r.status_code == 200 and r.json()["status"] == "cancelled", r.text
    t0 = time.monotonic()
    r = cb.post(f"/api/jobs/{job}/cancel")  # running at A: A ends it
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "cancelled" and "at station B" in r.json()["error"], r.json()
    assert time.monotonic() - t0 < 10
    assert ca.get(f"/api/jobs/{job}").json()["status"] == "cancelled"
    _until(lambda: not _alive(procs), 15, "the job's process group at A to end")
    assert _cohort_status(url, cohort_id) == "cancelled"
    assert ca.get(f"/api/sweeps/{sweep.json()['sweep_id']}").json()["meta"]["status"] == "cancelled"
    assert cb.post(f"/api/jobs/{job}/cancel").status_code == 409  # over
    assert cb.post("/api/jobs/no-such-job/cancel").status_code == 404


def test_a_report_built_at_a_downloads_in_every_format_at_b(lab):
    url, (_a, ca), (_b, cb) = lab
    codes = ("LJ1", "LJ2", "LJ3", "LJ4")
    write_synthetic_store(url, subjects=codes)
    r = ca.post("/api/datasets", json={"task_kind": "path", "source": "virtual", "seed": 3, "subjects": list(codes)})
    assert r.status_code == 202, r.text
    job = wait_job(ca, r.json()["job_id"])
    assert job["status"] == "done", job.get("error")
    (d,) = job["result"]["datasets"]
    r = ca.post("/api/training", json={"dataset_id": d["id"], "classifiers": ["baseline", "contact_time"], "seed": 1})
    assert r.status_code == 202 and wait_job(ca, r.json()["job_id"])["status"] == "done"
    r = ca.post("/api/reports", json={"dataset_ids": [d["id"]], "title": "lab report", "boot": 100})
    assert r.status_code == 202, r.text
    assert wait_job(cb, r.json()["job_id"], timeout=400)["status"] == "done"  # followed from B
    rid = r.json()["report_id"]
    html_a, html_b = ca.get(f"/api/reports/{rid}"), cb.get(f"/api/reports/{rid}")
    assert html_b.status_code == 200 and html_b.text == html_a.text and "lab report" in html_b.text
    linked = sorted(set(re.findall(rf'(?:src|href)="/api/reports/{rid}/([^"#?]+)"', html_b.text)))
    assert any(n.endswith(".csv") for n in linked) and any(n.endswith(".js") for n in linked), linked
    for path, media in [(f"{rid}.pdf", "application/pdf"), (f"{rid}.zip", "application/zip"), (f"{rid}.json", None)]:
        got_a, got_b = ca.get(f"/api/reports/{path}"), cb.get(f"/api/reports/{path}")
        assert got_b.status_code == 200, (path, got_b.text[:200])
        assert got_b.content == got_a.content, path
        if media:
            assert got_b.headers["content-type"] == media
    assert cb.get(f"/api/reports/{rid}.pdf").content.startswith(b"%PDF")
    names = zipfile.ZipFile(io.BytesIO(cb.get(f"/api/reports/{rid}.zip").content)).namelist()
    assert any(n.endswith("index.html") for n in names)
    for name in linked:  # every file the HTML links to: CSV tables, scripts, figures
        got = cb.get(f"/api/reports/{rid}/{name}")
        assert got.status_code == 200 and got.content == ca.get(f"/api/reports/{rid}/{name}").content, name
    assert cb.get(f"/api/reports/{rid}/no-such-file.csv").status_code == 404
    assert cb.delete(f"/api/reports/{rid}").status_code == 204
    assert ca.get(f"/api/reports/{rid}.pdf").status_code == 404  # gone for every station


def test_a_station_killed_mid_job_shows_its_job_interrupted_at_the_others(lab, tmp_path):
    url, (_a, ca), _ = lab
    c_dir = tmp_path / "station-c"
    c_dir.mkdir()
    with live_server(c_dir, extra_env={"DATABASE_URL": url, "ACLAB_STATION": "C"}, wait_servo=False) as c:
        with operator_client(c.base_url) as cc:
            pid = _protocol(cc, "lab-jobs-c")
            job = cc.post("/api/simulate", json={"subjects": 200, "seed": 4, "protocol_id": pid, "workers": 1}).json()
            running = _until(
                lambda: (j := ca.get(f"/api/jobs/{job['job']}").json())["progress"] > 0 and j, 240, "C's job"
            )
            procs = _job_processes(c)
            assert procs
            os.kill(c.pid, signal.SIGKILL)  # the station dies; nobody restarts it
            c.wait(10)
            t0 = time.monotonic()
            gone = _until(
                lambda: (j := ca.get(f"/api/jobs/{job['job']}").json())["status"] == "interrupted" and j,
                LEASE_S + REAP_S + 30,
                "A to see C's job interrupted",
            )
            assert time.monotonic() - t0 >= LEASE_S - 2  # not before its lease ran out
            assert "station C stopped answering" in gone["error"]
            _until(lambda: not _alive(procs), 15, "C's orphaned job to end itself")
            _until(
                lambda: _cohort_status(url, running["target"]["cohort_id"]) == "interrupted",
                REAP_S + 10,
                "the cohort row interrupted",
            )
            assert ca.post(f"/api/jobs/{job['job']}/cancel").status_code == 409


@pytest.mark.parametrize("how", ["kill", "stop"])
def test_a_restarted_sqlite_station_lists_its_job_interrupted(tmp_path, how):
    """One station on SQLite: killed (kill -9) or stopped (SIGTERM) mid-job, then started again, it lists the
    job `interrupted` — at once, not after a lease — and its cohort row too."""
    url = f"sqlite:///{tmp_path / 'aclab.db'}"
    with live_server(tmp_path, wait_servo=False) as s1, operator_client(s1.base_url) as c1:
        pid = _protocol(c1, "restart")
        job = c1.post("/api/simulate", json={"subjects": 200, "seed": 5, "protocol_id": pid, "workers": 1}).json()[
            "job"
        ]
        running = _until(lambda: (j := c1.get(f"/api/jobs/{job}").json())["progress"] > 0 and j, 240, "the job")
        procs = _job_processes(s1)
        s1.send_signal(signal.SIGKILL if how == "kill" else signal.SIGTERM)
        s1.wait(30)
    _until(lambda: not _alive(procs), 15, "the job's processes to end with their server")
    with live_server(tmp_path, wait_servo=False) as s2, operator_client(s2.base_url) as c2:
        got = c2.get(f"/api/jobs/{job}").json()
        assert got["status"] == "interrupted", got
        assert ("restarted" if how == "kill" else "stopped") in got["error"]
        assert [j["id"] for j in c2.get("/api/jobs", params={"active": True}).json()] == []
        assert c2.get(f"/api/simulate/{job}").json()["status"] == "interrupted"
        assert _cohort_status(url, running["target"]["cohort_id"]) == "interrupted"
        cid = running["target"]["cohort_id"]
        with Session(get_engine(url)) as s:  # it counted the trials it stored before it stopped: all kept
            kept = s.scalar(select(func.count()).select_from(Trial).where(Trial.cohort_id == cid))
            assert s.get(Cohort, cid).params["n_trials"] == kept >= 1
