"""Analysis endpoints against a real server and SQLite file: datasets from filters, training job with
progress, a failing job with a clear message, evaluations, reports (HTML/PDF/ZIP/CSV), 422s and 404s.

Trials are synthetic but stored through the real sample writer: path-following trials detour around each
obstacle (long force bump, tip at R_o + 0.5 mm → labelled intentional) and touch the tube elsewhere (short
weak bumps → unintentional); target-reaching trials push through not-helpful walls (intentional) and
touch helpful ones lightly (unintentional).
"""

from __future__ import annotations

import io
import json
import re
import time
import zipfile

import numpy as np
import pytest
from sqlalchemy.orm import Session

from models.registry import DEFAULT_CLASSIFIERS
from tests.support import live_server, operator_client

SUBJECTS = ("S01", "S02", "S03", "S04")
FAST_HMM = {"hmm": {"n_states": 5, "n_restarts": 1, "n_iter": 15, "max_buffers": 400}}  # keeps the test fast


def _bump(n: int, amp: float, rise: float, rng) -> np.ndarray:
    """A force profile > 0 on every sample: rises over `rise`·n samples, then falls."""
    u = (np.arange(n) + 0.5) / n
    shape = np.where(u < rise, np.sin(0.5 * np.pi * u / rise), np.cos(0.5 * np.pi * (u - rise) / (1 - rise)))
    return amp * np.clip(shape, 0.02, None) * (1 + 0.05 * rng.standard_normal(n)).clip(0.5)


def _trial(kind: str, task, rng) -> np.ndarray:
    from models.segments import channel_index

    idx = channel_index()
    events = []  # (sample start, n, amp, rise, tip (x, y), intent, element)
    t = 0.5
    if kind == "path":
        for c in task.obstacles:
            d = rng.uniform(1.2, 2.2)
            events.append(
                (t, d, rng.uniform(1.0, 2.0), rng.uniform(0.35, 0.6), (c[0], c[1] + task.obstacle_radius + 5e-4), 1, -1)
            )
            t += d + rng.uniform(0.4, 0.8)
        far = task.path.points[
            np.linalg.norm(task.path.points[:, None] - task.obstacles[None], axis=2).min(1)
            > task.obstacle_radius + 8e-3
        ]
        for _ in range(4):
            d = rng.uniform(0.15, 0.9)
            p = far[rng.integers(len(far))]
            events.append((t, d, rng.uniform(0.2, 1.1), rng.uniform(0.2, 0.8), tuple(p), -1, -1))
            t += d + rng.uniform(0.3, 0.6)
    else:
        for k, (tg, helpful) in enumerate(zip(task.targets, task.helpful)):
            if helpful:
                for _ in range(2):
                    d = rng.uniform(0.15, 0.9)
                    events.append((t, d, rng.uniform(0.2, 1.0), rng.uniform(0.2, 0.8), tuple(tg), -1, k))
                    t += d + rng.uniform(0.3, 0.6)
            else:
                d = rng.uniform(1.5, 2.8)
                events.append((t, d, rng.uniform(0.6, 1.5), rng.uniform(0.4, 0.7), tuple(tg), 1, k))
                t += d + rng.uniform(0.4, 0.8)
    n_total = int((t + 0.5) * 1000)
    a = np.zeros((n_total, len(idx)))
    a[:, idx["t_sim"]] = a[:, idx["t_cpu"]] = np.arange(n_total) / 1000.0
    a[:, idx["element"]] = -1
    start = task.path.points[0] if kind == "path" else task.centre
    a[:, idx["x"]], a[:, idx["y"]] = start[0], start[1]
    for t0, d, amp, rise, tip, intent, element in events:
        s, n = int(t0 * 1000), int(d * 1000)
        f = _bump(n, amp, rise, rng)
        a[s : s + n, idx["fx"]] = f
        a[s : s + n, idx["penetration"]] = f / task.K
        a[s : s + n, idx["x"]], a[s : s + n, idx["y"]] = tip
        a[s : s + n, idx["intent"]] = intent
        a[s : s + n, idx["element"]] = element
    return a


def write_synthetic_store(
    database_url: str, subjects=SUBJECTS, trials_per_kind: int = 2, seed: int = 0, cohorts: int = 0
) -> dict:
    """Write a small synthetic study (subjects × kinds × trials) through backend.db.sample_writer.write_trials;
    with `cohorts` > 0 the subjects are dealt into that many cohort rows (seeds 0, 1, …), as a virtual cohort's."""
    from backend.db.engine import get_engine
    from backend.db.models import Cohort, Subject
    from backend.db.sample_writer import write_trials
    from device.default_protocol import DEFAULT_PROTOCOL
    from device.tasks import build_task, spec_kind, spec_to_dict

    rng = np.random.default_rng(seed)
    specs = {
        "path": [s for s in DEFAULT_PROTOCOL if spec_kind(s) == "path"][:trials_per_kind],
        "target": [s for s in DEFAULT_PROTOCOL if spec_kind(s) == "target"][:trials_per_kind],
    }
    with Session(get_engine(database_url)) as s, s.begin():
        rows = [Subject(code=c) for c in subjects]
        s.add_all(rows)
        s.flush()
        subject_ids = {c: r.id for c, r in zip(subjects, rows)}
        groups = [
            Cohort(
                name=f"synthetic {i}",
                params={"seed": i, "n_subjects": len(subjects[i::cohorts]), "preset": "synthetic"},
            )
            for i in range(cohorts)
        ]
        s.add_all(groups)
        s.flush()
        cohort_of = {c: groups[i % cohorts].id for i, c in enumerate(subjects)} if cohorts else {}
    trials, expected = [], {k: {"intentional": 0, "unintentional": 0} for k in specs}
    for code in subjects:
        for kind, ss in specs.items():
            for spec in ss:
                task = build_task(spec)
                n_int = len(task.obstacles) if kind == "path" else int(np.sum(~task.helpful))
                expected[kind]["intentional"] += n_int
                expected[kind]["unintentional"] += 4 if kind == "path" else 2 * int(np.sum(task.helpful))
                trials.append(
                    dict(
                        samples=_trial(kind, task, rng),
                        source="virtual",
                        subject_id=subject_ids[code],
                        task_snapshot={"kind": kind, "spec": spec_to_dict(spec), "name": kind},
                        params={"synthetic": True, "seed": seed},
                        cohort_id=cohort_of.get(code),
                    )
                )
    return {"trial_ids": write_trials(database_url, trials), "subject_ids": subject_ids, "expected": expected}


def wait_job(client, job_id: str, timeout: float = 240.0) -> dict:
    """Poll a job to its end; records the progress seen and the server's /api/health latency meanwhile."""
    deadline = time.monotonic() + timeout
    seen, health = [], []
    while time.monotonic() < deadline:
        j = client.get(f"/api/jobs/{job_id}").json()
        seen.append(j["progress"])
        if j["status"] in ("done", "failed"):
            j["seen_progress"], j["health_latency"] = seen, health
            return j
        t = time.perf_counter()
        assert client.get("/api/health").status_code == 200
        health.append(time.perf_counter() - t)
        time.sleep(0.2)
    raise TimeoutError(job_id)


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-analysis")
    with live_server(data, wait_servo=False) as proc:  # jobs only, no trial
        url = f"sqlite:///{data / 'aclab.db'}"
        store = write_synthetic_store(url)
        client = operator_client(proc.base_url)
        try:
            yield client, store, data
        finally:
            client.close()


@pytest.fixture(scope="module")
def chain(api):
    """datasets → training (all four) → report, through the API."""
    client, store, data = api
    r = client.post("/api/datasets", json={"task_kind": "both", "source": "virtual", "seed": 3})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["job_id"])
    assert job["status"] == "done", job["error"]
    datasets = job["result"]["datasets"]
    trained = {}
    for d in datasets:
        r = client.post(
            "/api/training", json={"dataset_id": d["id"], "mode": "prefixes", "seed": 1, "params": FAST_HMM}
        )
        assert r.status_code == 202, r.text
        trained[d["id"]] = wait_job(client, r.json()["job_id"])
    r = client.post(
        "/api/reports", json={"dataset_ids": [d["id"] for d in datasets], "title": "API study", "boot": 200}
    )
    assert r.status_code == 202, r.text
    report_job = wait_job(client, r.json()["job_id"])
    return datasets, trained, r.json()["report_id"], report_job


@pytest.mark.slow
def test_dataset_sizes_match_the_store(api, chain):
    client, store, _ = api
    datasets, _, _, _ = chain
    assert sorted(d["kind"] for d in datasets) == ["path", "target"]
    for d in datasets:
        got = client.get(f"/api/datasets/{d['id']}").json()
        assert got["sizes"] == d["sizes"] and got["n_trials"] == 2 * len(SUBJECTS)
        tr, va = got["sizes"]["train"], got["sizes"]["validation"]
        # stratified halves: each class split evenly (differs by at most one)
        for cls in ("intentional", "unintentional"):
            assert abs(tr[cls] - va[cls]) <= 1 and tr[cls] > 0
        # every constructed detour / wall push labelled intentional, every touch unintentional
        total = {c: tr[c] + va[c] for c in ("intentional", "unintentional")}
        assert total == store["expected"][d["kind"]]


@pytest.mark.slow
def test_training_job_progress_and_models(api, chain):
    client, _, _ = api
    datasets, trained, _, _ = chain
    for did, job in trained.items():
        assert job["status"] == "done", job["error"]
        assert job["progress"] == 1.0 and len(job["result"]["model_ids"]) == len(DEFAULT_CLASSIFIERS)
        # progress only grows, and the server kept answering while the job trained in its own process
        assert job["seen_progress"] == sorted(job["seen_progress"])
        assert job["health_latency"] and max(job["health_latency"]) < 1.0
        models = client.get("/api/models", params={"dataset_id": did}).json()
        assert sorted(m["name"] for m in models) == sorted(DEFAULT_CLASSIFIERS)  # both baselines included
        assert all(m["mode"] == "prefixes" for m in models if m["name"] in ("stnn", "spnn"))


@pytest.mark.slow
def test_report_files(api, chain):
    client, _, _ = api
    _, _, rid, job = chain
    assert job["status"] == "done", job["error"]
    page = client.get(f"/api/reports/{rid}")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    for sid in ("headline", "path-tmin", "target-tmin", "path-roc", "target-sensitivity", "reproducibility"):
        assert f'id="{sid}"' in page.text
    assert f'<script src="/api/reports/{rid}/plotly.min.js">' in page.text
    assert "cluster bootstrap over subjects, B = 200," in page.text  # the resamples asked for, recorded
    assert f'href="/api/reports/{rid}/csv/path_tmin_hmm.csv"' in page.text and 'href="#path-dataset"' in page.text
    js = client.get(f"/api/reports/{rid}/plotly.min.js")
    assert js.status_code == 200 and len(js.content) > 1_000_000
    pdf = client.get(f"/api/reports/{rid}.pdf")
    assert pdf.content.startswith(b"%PDF-") and pdf.content.rstrip().endswith(b"%%EOF")
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/reports/{rid}.zip").content))
    assert z.testzip() is None and "csv/path_tmin_hmm.csv" in z.namelist()
    csv = client.get(f"/api/reports/{rid}/csv/target_tmin_stnn.csv")
    assert csv.status_code == 200 and csv.text.startswith("task,sp_level,classifier,")  # numeric long form
    assert csv.text == z.read("csv/target_tmin_stnn.csv").decode()
    info = client.get(f"/api/reports/{rid}.json").json()
    assert info["status"] == "done" and len(info["headline"]["rows"]) == 10
    evals = client.get("/api/evaluations").json()
    assert len(evals) == 10 and all(0.0 <= e["auc"]["1"] <= 1.0 for e in evals)  # 2 datasets × 5 classifiers
    # confusion at Γ(1 s) of Sp 90 %: the achieved Sp is at least the level, counts add up to the dataset
    ev = evals[0]
    c = client.get(f"/api/evaluations/{ev['id']}/confusion", params={"t": 1.0, "sp_level": 0.9}).json()
    (tn, fp), (fn, tp) = c["matrix"]
    assert tn + fp == ev["n_neg"] and fn + tp == ev["n_pos"] and c["sp"] >= 0.9 and c["t"] == 1.0
    row90 = next(r for r in ev["tmin"] if r["sp_level"] == 0.9)
    c2 = client.get(f"/api/evaluations/{ev['id']}/confusion", params={"t": row90["t"], "sp_level": 0.9}).json()
    assert c2["se"] == pytest.approx(row90["se"])
    r = client.get(f"/api/evaluations/{ev['id']}/confusion", params={"t": 9.0, "threshold": 0.0})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "t"]


# A selection without intentional segments is now refused when the dataset is built (422 naming the
# field): tests/api/test_operator_day.py::test_a_dataset_that_cannot_train_is_refused_at_build_time.


def test_bad_requests_are_422_with_the_field(api):
    client, _, _ = api
    cases = [
        ("/api/datasets", {"task_kind": "circle", "source": "virtual"}, ["body", "task_kind"]),
        ("/api/datasets", {"seed": -1, "source": "virtual"}, ["body", "seed"]),
        ("/api/datasets", {"subjects": ["nobody"], "source": "virtual"}, ["body", "subjects"]),
        ("/api/datasets", {"label_margin": 1.0, "source": "virtual"}, ["body", "label_margin"]),
        ("/api/datasets", {"task_kind": "path"}, ["body", "source"]),
        ("/api/training", {"dataset_id": 1, "classifiers": ["svm"]}, ["body", "classifiers", 0]),
        ("/api/training", {"dataset_id": 1, "classifiers": []}, ["body", "classifiers"]),
        ("/api/training", {"dataset_id": 1, "mode": "all"}, ["body", "mode"]),
        ("/api/training", {"dataset_id": 1, "params": {"hmm": {"n_statez": 3}}}, ["body", "params", "hmm", "n_statez"]),
        ("/api/training", {}, ["body", "dataset_id"]),
        ("/api/evaluations", {"model_ids": []}, ["body", "model_ids"]),
        ("/api/reports", {"dataset_ids": []}, ["body", "dataset_ids"]),
        ("/api/reports", {"dataset_ids": [1], "replicate": "often"}, ["body", "replicate"]),
        ("/api/reports", {"dataset_ids": [1], "boot": 5}, ["body", "boot"]),
        ("/api/reports", {"dataset_ids": [1], "boot": 10**9}, ["body", "boot"]),
    ]
    for url, body, loc in cases:
        r = client.post(url, json=body)
        assert r.status_code == 422, (url, body, r.text)
        assert any(d["loc"] == loc for d in r.json()["detail"]), (loc, r.json())


def test_unknown_ids_are_404(api):
    client, _, _ = api
    for url in (
        "/api/datasets/9999",
        "/api/jobs/nope",
        "/api/models/9999",
        "/api/evaluations/9999",
        "/api/reports/9999",
        "/api/reports/9999.zip",
        "/api/reports/9999.pdf",
        "/api/reports/9999/csv/x.csv",
    ):
        assert client.get(url).status_code == 404, url
    for url, body in (
        ("/api/training", {"dataset_id": 9999}),
        ("/api/evaluations", {"model_ids": [9999]}),
        ("/api/reports", {"dataset_ids": [9999]}),
    ):
        assert client.post(url, json=body).status_code == 404, url


def test_operator_sign_in_required(api):
    import httpx

    client, _, _ = api
    r = httpx.get(str(client.base_url) + "/api/datasets")
    assert r.status_code == 401


@pytest.mark.slow
def test_cli_analyse_prints_where_the_report_is(tmp_path):
    import os
    import subprocess
    import sys

    from backend.db import Database
    from tests.support import ROOT

    Database(f"sqlite:///{tmp_path / 'aclab.db'}").startup(None)
    six = ("S01", "S02", "S03", "S04", "S05", "S06")
    write_synthetic_store(f"sqlite:///{tmp_path / 'aclab.db'}", subjects=six, trials_per_kind=1, cohorts=2)
    env = dict(os.environ, ACLAB_DATA_DIR=str(tmp_path))
    env.pop("DATABASE_URL", None)
    cmd = [sys.executable, "-m", "backend.cli", "analyse"]
    bad = subprocess.run(cmd + ["--classifiers", "svm"], env=env, cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "--classifiers: unknown svm" in bad.stderr
    out = tmp_path / "out"
    bad = subprocess.run(cmd + ["--cohorts", "1,x"], env=env, cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "--cohorts: comma-separated cohort ids" in bad.stderr
    args = ["--seed", "4", "--classifiers", "stnn,baseline,contact_time", "--out", str(out), "--boot", "100"]
    ok = subprocess.run(cmd + args, env=env, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert ok.returncode == 0, ok.stderr[-2000:]
    head = json.loads((out / "headline.json").read_text())
    assert [c["seed"] for c in head["cohorts"]] == [0, 1] and head["protocol"]["split_seed"] == 4
    assert re.fullmatch(r"[0-9a-f]{7,40}(\+changes)?", head["revision"]) and "--boot 100" in head["command"]
    assert head["bootstrap"]["B"] == 100 and len(head["machine"]["load_start"]) == 3
    rows = head["results"]["path"][head["headline_against"]]["rows"]
    fa = next(r for r in rows if (r["who"], r["figure"], r["level"]) == ("StNN", "false_alarm", 0.9))
    assert len(fa["cohorts"]) == 2 and 0.0 <= fa["value"] <= 1.0
    assert {v["recogniser"] for v in head["verdicts"][head["headline_against"]]["baselines"]["path"]} == {"StNN"}
    assert f"HTML {out / 'index.html'}" in ok.stdout and f"ZIP  {out / 'report.zip'}" in ok.stdout
    with zipfile.ZipFile(out / "report.zip") as z:
        assert z.testzip() is None and "csv/path_tmin_stnn.csv" in z.namelist()
