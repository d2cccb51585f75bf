"""/api/sweeps against a real uvicorn server: a bad grid is a 422 naming the field and stores nothing; a
2-point stiffness sweep (3 virtual subjects × 3 path tasks) runs as a job with per-point progress, its
results and report are read back."""

from __future__ import annotations

import csv
import io
import time

import httpx
import pytest

from backend.sweeps import MAX_POINTS

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`): sweeps run as jobs


@pytest.fixture(scope="module")
def tiny(op) -> int:
    """A protocol of the first three path tasks of the default protocol (keeps the sweep short)."""
    ids = [t["id"] for t in op.get("/api/tasks").json() if t["kind"] == "path"][:3]
    r = op.post("/api/protocols", json={"name": "sweep-test", "task_ids": ids})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def test_requires_operator(server):
    with httpx.Client(base_url=server.base_url) as anon:
        assert anon.post("/api/sweeps", json={"seeds": [1]}).status_code == 401
        assert anon.get("/api/sweeps").status_code == 401


@pytest.mark.parametrize(
    "body, loc",
    [
        ({"tube_radius": []}, ["body", "tube_radius"]),
        ({"tube_radius": [0.001, 0.5]}, ["body", "tube_radius", 1]),  # 500 mm: out of range
        ({"tube_radius": [0.001, "wide"]}, ["body", "tube_radius", 1]),
        ({"tube_radius": [0.009]}, ["body", "tube_radius", 0]),  # wider than the tasks' obstacles
        ({"tube_radius": [0.001, 0.001]}, ["body", "tube_radius"]),  # the same value twice
        ({"stiffness": [-5.0]}, ["body", "stiffness", 0]),
        ({"stiffness": [1e9]}, ["body", "stiffness", 0]),
        ({"preset": ["surgeon"]}, ["body", "preset", 0]),
        ({"preset": []}, ["body", "preset"]),
        ({"seeds": []}, ["body", "seeds"]),
        ({"seeds": [-1]}, ["body", "seeds", 0]),
        ({"subjects": 1}, ["body", "subjects"]),
        ({"classifiers": ["svm"]}, ["body", "classifiers", 0]),
        ({"protocol_id": 99999}, ["body", "protocol_id"]),
        ({"bogus": 1}, ["body", "bogus"]),
        ({"stiffness": [100.0 + i for i in range(8)], "seeds": list(range(7))}, ["body", "points"]),  # 56 > 48
        ({"seeds": list(range(MAX_POINTS + 1))}, ["body", "seeds"]),
        ({"name": "x" * 100_000}, ["body", "name"]),
    ],
)
def test_bad_grid_is_422_naming_the_field_and_stores_nothing(op, tiny, body, loc):
    r = op.post("/api/sweeps", json={"protocol_id": tiny, **body})
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"] == loc
    assert op.get("/api/sweeps").json() == []


def test_unknown_sweep_and_job_are_404(op):
    assert op.get("/api/sweeps/12345").status_code == 404
    assert op.get("/api/sweeps/12345/report.csv").status_code == 404
    assert op.get("/api/sweeps/jobs/nope").status_code == 404


@pytest.mark.slow
def test_sweep_job_runs_every_point_and_stores_its_results(op, tiny):
    body = {
        "protocol_id": tiny,
        "stiffness": [300.0, 900.0],
        "subjects": 3,
        "classifiers": ["baseline", "contact_time"],
        "n_boot": 100,
        "name": "K sweep",
    }
    r = op.post("/api/sweeps", json=body)
    assert r.status_code == 202, r.text
    started = r.json()
    assert started["points"] == 2
    job, sid = started["job"], started["sweep_id"]
    seen, messages = [], set()
    deadline = time.monotonic() + 300
    while True:
        st = op.get(f"/api/sweeps/jobs/{job}").json()
        seen.append(st["progress"])
        messages.add(st["message"].split(":")[0])
        if st["status"] in ("done", "failed") or time.monotonic() > deadline:
            break
        time.sleep(0.3)
    assert st["status"] == "done", st
    assert seen == sorted(seen) and st["progress"] == 1.0
    assert any(m.startswith("point 1/2 (own r, K 300 N/m") for m in messages), messages
    assert any(m.startswith("point 2/2 (own r, K 900 N/m") for m in messages), messages
    sw = op.get(f"/api/sweeps/{sid}").json()
    assert sw["meta"]["status"] == "done" and sw["name"] == "K sweep"
    assert [(p["position"], p["params"]["stiffness"], p["status"]) for p in sw["points"]] == [
        (0, 300.0, "done"),
        (1, 900.0, "done"),
    ]
    for p in sw["points"]:  # the stiffness reached the stored trials' tasks
        trials = [
            t for t in op.get("/api/trials", params={"source": "virtual"}).json() if t["cohort_id"] == p["cohort_id"]
        ]
        assert len(trials) == 9
        detail = op.get(f"/api/trials/{trials[0]['id']}").json()
        assert detail["task_snapshot"]["spec"]["K"] == p["params"]["stiffness"]
    rows = list(csv.DictReader(io.StringIO(op.get(f"/api/sweeps/{sid}/report.csv").text)))
    assert [(r["point"], r["stiffness [N/m]"], r["classifier"]) for r in rows] == [
        ("1", "300.0", "baseline"),
        ("1", "300.0", "contact_time"),
        ("2", "900.0", "baseline"),
        ("2", "900.0", "contact_time"),
    ]
    for r in rows:
        assert float(r["latency_lo [s]"]) <= float(r["latency [s]"]) <= float(r["latency_hi [s]"])
    page = op.get(f"/api/sweeps/{sid}/report.html").text
    assert "Against stiffness" in page and "300 N/m" in page and "900 N/m" in page
    listed = op.get("/api/sweeps").json()
    assert listed[0]["id"] == sid and listed[0]["points"] == 2 and listed[0]["done"] == 2


def test_a_full_queue_is_429_and_keeps_no_sweep_and_a_cancelled_sweep_says_so(op, tiny):
    """Sweeps fill the job queue (one running, ACLAB_MAX_QUEUED_JOBS = 8 waiting): the next POST is a 429 and
    its sweep is not kept; cancelling the jobs shows the sweeps as cancelled."""
    before = {s["id"] for s in op.get("/api/sweeps").json()}
    body = {"protocol_id": tiny, "seeds": [1], "subjects": 2, "classifiers": ["baseline"], "n_boot": 100}
    started, refused = [], None
    for _ in range(12):
        r = op.post("/api/sweeps", json=body)
        if r.status_code == 429:
            refused = r
            break
        assert r.status_code == 202, r.text
        started.append(r.json())
    assert refused is not None and "limit" in refused.json()["detail"]
    listed = {s["id"] for s in op.get("/api/sweeps").json()} - before
    assert listed == {s["sweep_id"] for s in started}  # the refused sweep was not kept
    for s in started:
        assert op.post(f"/api/jobs/{s['job']}/cancel").status_code in (200, 409)
    for s in started:
        job = op.get(f"/api/sweeps/jobs/{s['job']}").json()["status"]
        assert op.get(f"/api/sweeps/{s['sweep_id']}").json()["meta"]["status"] == (
            "done" if job == "done" else "cancelled"
        )


def test_a_cancelled_sweep_says_so_with_its_error(op, tiny):
    """Issue 24: a sweep whose job ended without finishing it showed `error: null`; now the job's reason."""
    r = op.post("/api/sweeps", json={"protocol_id": tiny, "subjects": 2, "classifiers": ["baseline"], "name": "c"})
    assert r.status_code == 202, r.text
    job, sid = r.json()["job"], r.json()["sweep_id"]
    assert op.post(f"/api/jobs/{job}/cancel").status_code == 200
    sw = op.get(f"/api/sweeps/{sid}").json()
    assert sw["meta"]["status"] == "cancelled" and sw["meta"]["error"] == "cancelled by the operator"
    (listed,) = [x for x in op.get("/api/sweeps").json() if x["id"] == sid]
    assert listed["status"] == "cancelled" and listed["error"] == "cancelled by the operator"
