"""Trials against a real server: list filters, metadata with the task snapshot and m/q/ΔT_real, CSV and
npz downloads, and a trial left running by a crashed writer is "interrupted" after a server restart."""

from __future__ import annotations

import csv
import io
import json
import time
from datetime import timedelta

import numpy as np
import pytest

from backend.db.models import utcnow
from backend.db.sample_writer import TrialWriter, write_trial
from backend.db.samples import CHANNELS
from bench.store_synthetic import synthetic_trial
from tests.support import live_server, operator_client

RUNS_TRIALS = False  # trials are written to the store, none runs live: the server warms no servo process


@pytest.fixture(scope="module")
def recorded(server, op):
    tasks = op.get("/api/tasks").json()
    path_id = next(t["id"] for t in tasks if t["kind"] == "path")
    target_id = next(t["id"] for t in tasks if t["kind"] == "target")
    subj = op.post("/api/subjects", json={"code": "TR-1"}).json()["id"]
    url = server.database_url
    a = synthetic_trial(1100, seed=5)
    ids = {
        "mouse": write_trial(
            url, a, task_id=path_id, source="mouse", subject_id=subj, m=1.0005, q=-0.0012, dt_real=1e-3
        ),
        "virtual": write_trial(
            url, synthetic_trial(300, seed=6), task_id=target_id, source="virtual", params={"model": "lqr", "seed": 3}
        ),
    }
    w = TrialWriter.open(url, task_id=target_id, source="mouse", subject_id=subj)
    w.write_chunk(a[:250])
    w.finish("aborted")
    ids["aborted"] = w.trial_id
    return ids, a, subj


def test_list_and_filters(op, recorded):
    ids, _, subj = recorded
    everything = {t["id"] for t in op.get("/api/trials").json()}
    assert set(ids.values()) <= everything

    def q(**p):
        return [t["id"] for t in op.get("/api/trials", params=p).json()]

    assert ids["virtual"] in q(source="virtual") and ids["mouse"] not in q(source="virtual")
    assert ids["mouse"] in q(task_kind="path") and ids["virtual"] not in q(task_kind="path")
    assert set(q(subject_id=subj)) == {ids["mouse"], ids["aborted"]}
    assert q(status="aborted", subject_id=subj) == [ids["aborted"]]
    assert op.get("/api/trials", params={"source": "keyboard"}).json()["detail"][0]["loc"] == ["query", "source"]


def test_detail_has_snapshot_and_realtime_block(op, recorded):
    ids, _, _ = recorded
    t = op.get(f"/api/trials/{ids['mouse']}").json()
    assert (t["m"], t["q"], t["dt_real"], t["n_samples"], t["status"]) == (1.0005, -0.0012, 1e-3, 1100, "completed")
    assert t["subject_code"] == "TR-1" and t["task_kind"] == "path"
    assert t["task_snapshot"]["kind"] == "path" and "tube_radius" in t["task_snapshot"]["spec"]
    assert [tuple(c) for c in t["channels"]] == CHANNELS
    assert op.get(f"/api/trials/{ids['virtual']}").json()["params"] == {"model": "lqr", "seed": 3}
    assert op.get("/api/trials/999999").status_code == 404


def test_csv_download_one_row_per_sample_with_units(op, recorded):
    ids, a, _ = recorded
    r = op.get(f"/api/trials/{ids['mouse']}/samples.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    lines = r.text.splitlines()
    meta = dict(line[2:].split(": ", 1) for line in lines if line.startswith("# "))  # the metadata lines first
    assert meta["trial"] == str(ids["mouse"]) and meta["source"] == "mouse" and meta["units"].startswith("SI")
    assert {"subject", "task", "session", "status", "n_samples"} <= set(meta)
    rows = list(csv.reader(io.StringIO("\n".join(x for x in lines if not x.startswith("#")))))
    assert rows[0][:3] == ["t_sim [s]", "t_cpu [s]", "q0 [rad]"] and rows[0][14] == "fx [N]"
    assert len(rows) == 1 + 1100
    assert np.array_equal(np.array(rows[1:], dtype=float), a)
    assert op.get("/api/trials/999999/samples.csv").status_code == 404


def test_npz_download(op, recorded):
    ids, a, _ = recorded
    r = op.get(f"/api/trials/{ids['aborted']}/samples.npz")
    z = np.load(io.BytesIO(r.content))
    assert np.array_equal(z["samples"], a[:250]) and list(z["units"])[:2] == ["s", "s"]
    meta = json.loads(str(z["metadata"]))
    assert meta["trial"] == ids["aborted"] and meta["status"] == "aborted" and meta["sample_rate_hz"] == 1000.0


def test_delete_trial(op, recorded):
    ids, _, _ = recorded
    assert op.delete(f"/api/trials/{ids['aborted']}").status_code == 204
    assert op.get(f"/api/trials/{ids['aborted']}").status_code == 404


@pytest.mark.slow
def test_running_trial_of_a_dead_writer_is_interrupted_after_restart(tmp_path):
    # neither server runs a trial itself: no need to wait for their servo processes to warm up
    with live_server(tmp_path, wait_servo=False) as proc:
        with operator_client(proc.base_url) as c:
            task = c.get("/api/tasks").json()[0]["id"]
        # a live trial of another process, with a short lease (the running server's reaper leaves it alone
        # while the lease holds: a lease-less running trial would be reaped at once)
        w = TrialWriter.open(
            proc.database_url, task_id=task, source="mouse", lease=("dead-writer", utcnow() + timedelta(seconds=4))
        )
        w.write_chunk(synthetic_trial(500)[:250])
        with operator_client(proc.base_url) as c:
            assert c.get(f"/api/trials/{w.trial_id}").json()["status"] == "running"
    time.sleep(4.5)  # the writer never renews its lease (it died): expired now
    # the writer never finishes; a new server process on the same database
    with live_server(tmp_path, init=False, wait_servo=False) as proc:
        with operator_client(proc.base_url) as c:
            t = c.get(f"/api/trials/{w.trial_id}").json()
    assert t["status"] == "interrupted" and t["n_samples"] == 250 and t["ended_at"] is not None
