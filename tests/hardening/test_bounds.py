"""Issue 24 on a real server: no request can stall the lab, and every promised status is the real one.

Before: POST /api/protocols with 200,000 task ids held the store's write lock ~2.8 min (others got
"database is locked" → 500), POST /api/evaluations with model_ids [1]*200000 started a job that would write
~17 GB, POST /api/simulate accepted 64 workers, NUL in stored text was kept (SQLite), "database is locked"
answered 500, link tokens appeared in the websocket log lines, and a dataset with trained models was
deleted with them without a word.  (PostgreSQL's side of NUL and of a held lock: test_store_statuses.py.)"""

from __future__ import annotations

import asyncio
import json
import sqlite3
import statistics
import subprocess
import sys
import threading
import time

import httpx
import pytest
import websockets

from backend.limits import MAX_MODEL_IDS, MAX_PROTOCOL_ITEMS, max_workers
from tests.support import ROOT

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)
N = 200_000
WORKSPACE = dict(x_min=-0.09, x_max=0.09, y_min=-0.07, y_max=0.005, z_min=-0.02, z_max=0.02)
HUGE = [  # (method, path, body with a list of N items, the loc of the 422)
    ("POST", "/api/protocols", {"name": "huge", "task_ids": [1] * N}, ["body", "task_ids"]),
    ("PUT", "/api/protocols/1", {"name": "huge", "task_ids": [1] * N}, ["body", "task_ids"]),
    ("POST", "/api/evaluations", {"model_ids": [1] * N}, ["body", "model_ids"]),
    ("POST", "/api/datasets/preview", {"source": "virtual", "trial_ids": [1] * N}, ["body", "trial_ids"]),
    ("POST", "/api/datasets", {"source": "virtual", "subjects": ["a"] * N}, ["body", "subjects"]),
    ("POST", "/api/reports", {"dataset_ids": [1] * N}, ["body", "dataset_ids"]),
    ("POST", "/api/sweeps", {"seeds": [1] * N}, ["body", "seeds"]),
    ("PUT", "/api/workspace", {**WORKSPACE, "tau_max": [0.3] * N}, ["body", "tau_max"]),
    ("POST", "/api/training", {"dataset_id": 1, "classifiers": ["hmm"] * 170_000}, ["body", "classifiers"]),
]


class Others:
    """Another operator client meanwhile: creates a subject and lists protocols in a loop (status, s)."""

    def __init__(self, base: str, cookies):
        self.client = httpx.Client(base_url=base, cookies=cookies, timeout=120)
        self.seen: list[tuple[int, float]] = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        k = 0
        while not self._stop.is_set():
            k += 1
            for call in (
                lambda k=k: self.client.post("/api/subjects", json={"code": f"S-other-{id(self)}-{k}"}),
                lambda: self.client.get("/api/protocols"),
            ):
                t0 = time.monotonic()
                status = call().status_code
                self.seen.append((status, time.monotonic() - t0))
            time.sleep(0.05)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(120)
        self.client.close()


def _typical_s(op) -> float:
    """Median time of a small request on this machine now (the budget below scales with it)."""
    times = []
    for _ in range(5):
        t0 = time.monotonic()
        assert op.get("/api/protocols").status_code == 200
        times.append(time.monotonic() - t0)
    return statistics.median(times)


@pytest.mark.slow
def test_200000_item_lists_are_422_at_once_and_the_store_answers_others_meanwhile(op, server):
    n_protocols = len(op.get("/api/protocols").json())
    budget = max(5.0, 60 * _typical_s(op))  # measured ≈ 0.1–1.5 s under load 14; before: 21 s and a 201
    took = {}
    with Others(server.base_url, op.cookies) as others:
        for method, path, body, loc in HUGE:
            text = json.dumps(body, separators=(",", ":"))  # compact: each body stays within the 1 MiB limit
            t0 = time.monotonic()
            r = op.request(method, path, content=text, headers={"content-type": "application/json"})
            took[path] = time.monotonic() - t0
            assert r.status_code == 422, (path, r.status_code, r.text[:300])
            assert r.json()["detail"][0]["loc"] == loc, (path, r.text[:300])
            assert took[path] < budget, (path, took[path], budget)
    print("200,000-item bodies answered in", {p: f"{s:.2f} s" for p, s in took.items()}, f"(budget {budget:.1f} s)")
    worst = max(s for _, s in others.seen)
    print(
        f"others meanwhile: {len(others.seen)} requests, statuses {sorted({c for c, _ in others.seen})}, max {worst:.2f} s"
    )
    assert others.seen and all(c in (200, 201) for c, _ in others.seen)
    assert worst < budget
    assert len(op.get("/api/protocols").json()) == n_protocols  # nothing stored


def test_id_lists_name_each_id_once_and_a_protocol_may_repeat_a_task(op):
    r = op.post("/api/evaluations", json={"model_ids": [7, 8, 7]})
    assert r.status_code == 422
    err = r.json()["detail"][0]
    assert err["loc"] == ["body", "model_ids", 2] and "model 7 is listed twice (items 0 and 2)" in err["msg"]
    r = op.post("/api/evaluations", json={"model_ids": list(range(1, MAX_MODEL_IDS + 2))})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "model_ids"]
    r = op.post("/api/datasets/preview", json={"source": "virtual", "subjects": ["A", "B", "A"]})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "subjects", 2]
    tid = op.get("/api/tasks").json()[0]["id"]
    r = op.post("/api/protocols", json={"name": "twice", "task_ids": [tid, tid]})  # a repeated trial
    assert r.status_code == 201 and r.json()["task_ids"] == [tid, tid]
    r = op.post("/api/protocols", json={"name": "too long", "task_ids": [tid] * (MAX_PROTOCOL_ITEMS + 1)})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "task_ids"]


def test_workers_are_at_most_the_cpus_in_the_api_and_the_cli(op, server):
    n = max_workers()
    r = op.post("/api/simulate", json={"subjects": 1, "workers": n + 1})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "workers"]
    doc = op.get("/openapi.json").json()["components"]["schemas"]["SimulateIn"]["properties"]["workers"]
    assert doc["maximum"] == n
    env = {**__import__("os").environ, "ACLAB_DATA_DIR": str(server.data_dir / "cli")}
    r = subprocess.run(
        [sys.executable, "-m", "backend.cli", "simulate", "--workers", str(n + 1), "--subjects", "1"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and f"--workers: must be at most {n}" in r.stderr, r.stderr


def test_nul_in_stored_text_is_422_naming_the_field_and_nothing_is_stored(op):
    r = op.post("/api/subjects", json={"code": "S-nul", "notes": "before\x00after"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "notes"]
    assert "NUL" in r.json()["detail"][0]["msg"]
    r = op.post("/api/tasks", json={"kind": "path", "name": "n", "spec": {"seed\x00": 1}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "spec", "seed\x00"]
    assert op.get("/api/s/abc%00def/session").status_code == 422  # a lookup by a NUL text, too
    assert all(s["code"] != "S-nul" for s in op.get("/api/subjects").json())


@pytest.mark.slow
def test_a_held_write_lock_is_503_with_retry_after_and_the_write_goes_through_after(op, server):
    """Another process holds SQLite's write lock longer than the busy timeout (10 s): the write waiting for
    it is answered 503 + Retry-After (it was a 500), reads go on, and once the lock is free it succeeds."""
    con = sqlite3.connect(server.data_dir / "aclab.db", isolation_level=None)
    try:
        con.execute("BEGIN IMMEDIATE")  # the write lock, as a long write would hold it
        t0 = time.monotonic()
        r = op.post("/api/subjects", json={"code": "S-locked"})
        waited = time.monotonic() - t0
        assert op.get("/api/protocols").status_code == 200  # WAL: reads are not blocked
    finally:
        con.rollback()
        con.close()
    assert r.status_code == 503, r.text
    assert r.headers["retry-after"] == "1" and "busy" in r.json()["detail"]
    assert waited >= 9.0  # the busy timeout was waited out first
    assert op.post("/api/subjects", json={"code": "S-locked"}).status_code == 201


def test_link_tokens_appear_in_no_log_line(op, server):
    """The websocket handshakes are logged by uvicorn's error logger, not the access log: both redact."""
    subj = op.post("/api/subjects", json={"code": "S-logs"}).json()
    sess = op.post("/api/sessions", json={"subject_id": subj["id"], "protocol_id": 1}).json()
    base = server.base_url.replace("http://", "ws://")

    async def knock(url):
        try:
            async with websockets.connect(url, open_timeout=20) as w:
                await asyncio.wait_for(w.recv(), 5)
        except (websockets.InvalidStatus, websockets.ConnectionClosed, TimeoutError):
            pass

    for path in (f"/ws/s/{sess['token']}/pointer", f"/s/{sess['token']}/view", "/ws/s/not-a-real-token/pointer"):
        asyncio.run(knock(base + path))
    httpx.get(server.base_url + f"/api/s/{sess['token']}/state")
    time.sleep(0.5)
    log = (server.data_dir / "server.log").read_text(errors="replace")
    assert '"WebSocket /ws/s/…/pointer"' in log  # the handshake lines are there, redacted
    assert sess["token"] not in log and "not-a-real-token" not in log


def _fake_trained_dataset(server) -> tuple[int, int]:
    """A dataset row and a model row trained on it, written into the server's store (a training job would
    take minutes; the route only counts the models)."""
    from backend.db import Database
    from backend.db.models import Dataset, FittedModel

    db = Database(server.database_url)
    with db.session() as s, s.begin():
        d = Dataset(name="with a model", kind="path", meta={})
        s.add(d)
        s.flush()
        m = FittedModel(dataset_id=d.id, name="hmm", kind="hmm", meta={})
        s.add(m)
        s.flush()
        return d.id, m.id


def test_a_dataset_with_trained_models_is_409_unless_asked_to_delete_them_with_it(op, server):
    did, mid = _fake_trained_dataset(server)
    r = op.delete(f"/api/datasets/{did}")
    assert r.status_code == 409 and f"1 trained model(s) ({mid})" in r.json()["detail"]
    assert "with_models=true" in r.json()["detail"]
    assert op.get(f"/api/datasets/{did}").status_code == 200  # still there, and so is its model
    assert op.delete(f"/api/datasets/{did}", params={"with_models": True}).status_code == 204
    assert op.get(f"/api/datasets/{did}").status_code == 404 and op.get(f"/api/models/{mid}").status_code == 404
