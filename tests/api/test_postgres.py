"""Two lab servers on one real PostgreSQL database (tests/pg.py), as a multi-station lab runs them.

Both serve at the same time: concurrent cohort jobs record trials through their own job processes, the same
subject code sent to both at once is created once (the other gets a 422 naming the field, never a 5xx),
each sees what the other stored; datasets → training → report run as jobs split over the two servers; a
study exported by one imports bit for bit into another lab's store, and at the other station (same
database) it is recognised as already stored; live mouse trials run on both stations at once under their
trial leases, and the other station refuses to act on a session whose live trial the store leases to the
first.
"""

from __future__ import annotations

import io
import threading
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack

import httpx
import numpy as np
import pytest

from backend.db.engine import Database
from backend.db.samples import read_trial
from backend.interchange.importer import import_upload
from tests.api.test_analysis import FAST_HMM, wait_job, write_synthetic_store
from tests.api.test_runner_api import cookie_header, subject_client
from tests.api.test_runner_fixtures import make_session
from tests.api.test_runner_integrity import drive_in_thread, glide, start_trial
from tests.pg import init_lab_database
from tests.support import live_server, operator_client, start_together

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def lab(pg, tmp_path_factory):
    url = pg.new_database("lab")
    env = {"DATABASE_URL": url}
    a_dir, b_dir = tmp_path_factory.mktemp("station-a"), tmp_path_factory.mktemp("station-b")
    init_lab_database(url, a_dir)  # the operator is created here, once: the two servers below start together
    with ExitStack() as stack:
        a, b = start_together(
            stack, live_server(a_dir, extra_env=env, init=False), live_server(b_dir, extra_env=env, init=False)
        )
        ca, cb = stack.enter_context(operator_client(a.base_url)), stack.enter_context(operator_client(b.base_url))
        yield url, ca, cb


def _protocol(c, name: str) -> int:
    tasks = c.get("/api/tasks").json()
    pick = [next(t for t in tasks if t["kind"] == "path")["id"]]
    r = c.post("/api/protocols", json={"name": name, "task_ids": pick})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def _wait_cohort(c, job: str) -> dict:
    deadline = time.monotonic() + 400
    while time.monotonic() < deadline:
        st = c.get(f"/api/simulate/{job}").json()
        if st["status"] in ("done", "failed"):
            return st
        time.sleep(0.5)
    raise TimeoutError(job)


def test_two_servers_record_at_the_same_time_without_interfering(lab):
    url, ca, cb = lab
    assert ca.get("/api/health").status_code == cb.get("/api/health").status_code == 200
    pa, pb = _protocol(ca, "station-a"), _protocol(cb, "station-b")
    ja = ca.post("/api/simulate", json={"subjects": 1, "seed": 11, "protocol_id": pa, "workers": 1}).json()["job"]
    jb = cb.post("/api/simulate", json={"subjects": 1, "seed": 12, "protocol_id": pb, "workers": 1}).json()["job"]
    with ThreadPoolExecutor(8) as ex:  # meanwhile: the same new subject code at both stations at once
        codes = list(ex.map(lambda c: c.post("/api/subjects", json={"code": "PG-RACE"}), [ca, cb] * 4))
    assert sorted(r.status_code for r in codes) == [201] + [422] * 7, [r.text for r in codes]
    assert all(r.json()["detail"][0]["loc"] == ["body", "code"] for r in codes if r.status_code == 422)
    sa, sb = _wait_cohort(ca, ja), _wait_cohort(cb, jb)
    assert sa["status"] == sb["status"] == "done", (sa, sb)
    ca_trials = {t["id"]: t for t in ca.get("/api/trials", params={"limit": 1000}).json()}
    cb_trials = {t["id"]: t for t in cb.get("/api/trials", params={"limit": 1000}).json()}
    assert ca_trials.keys() == cb_trials.keys()  # one store: each sees the other's trials
    by_cohort = {
        c: [t for t in ca_trials.values() if t["cohort_id"] == c]
        for c in (sa["result"]["cohort_id"], sb["result"]["cohort_id"])
    }
    assert len(set(by_cohort)) == 2 and all(len(v) == 1 for v in by_cohort.values())
    for (t,) in by_cohort.values():
        samples, meta = read_trial(url, t["id"])
        assert meta["status"] == "completed" and samples.shape[0] == t["n_samples"] > 1000
        assert np.all(np.diff(samples[:, 0]) > 0)  # every chunk in its place


def test_datasets_training_and_report_as_jobs_split_over_two_servers(lab):
    url, ca, cb = lab
    write_synthetic_store(url, subjects=("PG1", "PG2", "PG3", "PG4"))
    r = ca.post(
        "/api/datasets",
        json={"task_kind": "path", "source": "virtual", "seed": 3, "subjects": ["PG1", "PG2", "PG3", "PG4"]},
    )
    assert r.status_code == 202, r.text
    job = wait_job(ca, r.json()["job_id"])
    assert job["status"] == "done", job.get("error")
    (d,) = job["result"]["datasets"]
    r = cb.post(
        "/api/training",
        json={"dataset_id": d["id"], "classifiers": ["baseline", "stnn"], "seed": 1, "params": FAST_HMM},
    )
    assert r.status_code == 202, r.text
    assert wait_job(cb, r.json()["job_id"])["status"] == "done"
    assert len([m for m in ca.get("/api/models").json() if m["dataset_id"] == d["id"]]) == 2
    r = ca.post("/api/reports", json={"dataset_ids": [d["id"]], "title": "PG study", "boot": 200})
    assert r.status_code == 202, r.text
    assert wait_job(ca, r.json()["job_id"], timeout=400)["status"] == "done"
    rid = r.json()["report_id"]
    assert cb.get(f"/api/reports/{rid}.json").json()["title"] == "PG study"
    z = ca.get(f"/api/reports/{rid}.zip")
    assert z.status_code == 200 and any(n.endswith(".html") for n in zipfile.ZipFile(io.BytesIO(z.content)).namelist())


def test_study_exported_by_one_station_imports_elsewhere_and_is_a_duplicate_at_the_other(lab, tmp_path):
    """A's export imports bit for bit into another lab's store (a SQLite file); at station B, on the same
    PostgreSQL database, every trial is already stored: skipped, each file named, nothing added."""
    url, ca, cb = lab
    ids = [t["id"] for t in ca.get("/api/trials", params={"source": "virtual"}).json()][:3]
    r = ca.get("/api/interchange/export", params={"trial_ids": ",".join(map(str, ids))})
    assert r.status_code == 200
    other = f"sqlite:///{tmp_path / 'other-lab.db'}"
    Database(other).startup()
    out = import_upload(other, io.BytesIO(r.content), "study.zip")
    assert out["trials"] == 3 and out["skipped"] == []
    for orig, new in zip(ids, out["trial_ids"]):
        a, _ = read_trial(url, orig)
        b, meta = read_trial(other, new)
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)) and meta["source"] == "imported"
    before = cb.get("/api/trials").headers["x-total-count"]
    again = cb.post("/api/interchange/import", files={"file": ("s.zip", r.content)}).json()
    assert again["trials"] == 0 and [s["trial_id"] for s in again["skipped"]] == ids
    assert cb.get("/api/trials").headers["x-total-count"] == before


def test_live_sessions_on_both_servers_record_at_once_and_neither_acts_on_the_others_leased_session(lab):
    """A live mouse trial on each station at the same time (each server's servo process writes its own
    trial and renews its own lease in the one PostgreSQL store); the other station cannot start a second
    trial on a session that has a live one (the store's lease says whose it is); both end as the
    operator says, with their samples, and neither server's lease reaper touched the other's trial."""
    url, ca, cb = lab
    base_a, base_b = str(ca.base_url).rstrip("/"), str(cb.base_url).rstrip("/")
    sa, sb = make_session(ca, kinds=("path",)), make_session(cb, kinds=("path",))
    stop = threading.Event()
    with subject_client(base_a, sa) as subj_a, subject_client(base_b, sb) as subj_b:
        ta, tb = start_trial(base_a, ca, sa, subj_a), start_trial(base_b, cb, sb, subj_b)
        script = [glide((-0.02, -0.03), (-0.015, -0.03), 600.0)]
        threads = [
            drive_in_thread(base_a, sa["token"], cookie_header(subj_a), script, stop),
            drive_in_thread(base_b, sb["token"], cookie_header(subj_b), script, stop),
        ]
        try:
            n0 = {t: ca.get(f"/api/trials/{t}").json()["n_samples"] for t in (ta, tb)}
            # station B tries to start a second trial on station A's live session
            with httpx.Client(base_url=base_b, timeout=30, cookies=subj_a.cookies) as other:
                r = other.post(f"/api/s/{sa['token']}/begin")  # the store says A holds the trial's lease
                assert r.status_code == 409 and "another station" in r.json()["detail"], r.text
            time.sleep(1.5)
            for t in (ta, tb):  # both still recording, seen from either station
                tr_a, tr_b = ca.get(f"/api/trials/{t}").json(), cb.get(f"/api/trials/{t}").json()
                assert tr_a["status"] == tr_b["status"] == "running" and tr_a["n_samples"] > n0[t], tr_a
        finally:
            assert ca.post(f"/api/sessions/{sa['id']}/abort").status_code == 200
            assert cb.post(f"/api/sessions/{sb['id']}/abort").status_code == 200
            stop.set()
            for th in threads:
                th.join()
    for t in (ta, tb):
        tr = ca.get(f"/api/trials/{t}").json()
        assert tr["status"] == "aborted" and tr["params"]["end_reason"] == "the operator aborted the session", tr
        samples, _ = read_trial(url, t)
        assert samples.shape[0] == tr["n_samples"] > 1000 and np.all(np.diff(samples[:, 0]) > 0)
