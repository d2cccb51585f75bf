"""POST /api/simulate against a real uvicorn server: a virtual trial stored and read back like any trial."""

from __future__ import annotations

import io
import time

import httpx
import numpy as np
import pytest

from device.recorder import CHANNEL_NAMES
from tests.support import live_server

PASSWORD = "aclab-test-password"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-sim")
    # virtual trials run in the cohort job's own process, not on the server's servo processes: no wait for them
    with live_server(data, extra_env={"ACLAB_OPERATOR_PASSWORD": PASSWORD}, wait_servo=False) as proc:
        with httpx.Client(base_url=proc.base_url, timeout=30) as c:
            assert c.post("/api/auth/login", json={"password": PASSWORD}).status_code == 200
            yield c


def _small_protocol(c: httpx.Client) -> int:
    """A protocol of one path task and one target task of the default protocol (keeps the test short)."""
    tasks = c.get("/api/tasks").json()
    pick = [next(t for t in tasks if t["kind"] == "path")["id"], next(t for t in tasks if t["kind"] == "target")["id"]]
    r = c.post("/api/protocols", json={"name": "sim-test", "task_ids": pick})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def test_requires_operator(client):
    with httpx.Client(base_url=client.base_url) as anon:
        assert anon.post("/api/simulate", json={"subjects": 1, "seed": 1}).status_code == 401


@pytest.mark.parametrize(
    "body, field",
    [
        ({"subjects": 0, "seed": 1}, "subjects"),
        ({"subjects": 2, "seed": -3}, "seed"),
        ({"subjects": 1, "seed": 1, "protocol_id": 99999}, "protocol_id"),
        ({"subjects": 1, "seed": 1, "preset": "surgeon"}, "preset"),
        ({"subjects": 1, "seed": 1, "preset": 3}, "preset"),
        ({"subjects": 1, "seed": 1, "preset": "x" * 100_000}, "preset"),
    ],
)
def test_bad_input_names_the_field(client, body, field):
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["body", field]


def test_unknown_job_is_404(client):
    assert client.get("/api/simulate/nope").status_code == 404


@pytest.mark.slow
def test_virtual_trial_is_stored_and_read_back_like_any_trial(client):
    pid = _small_protocol(client)
    r = client.post("/api/simulate", json={"subjects": 1, "seed": 5, "protocol_id": pid, "preset": "learning"})
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    seen = []
    deadline = time.monotonic() + 300
    while True:
        st = client.get(f"/api/simulate/{job}").json()
        seen.append(st["progress"])
        if st["status"] in ("done", "failed") or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert st["status"] == "done", st
    assert seen == sorted(seen) and st["progress"] == 1.0
    cohort = st["result"]["cohort_id"]
    assert st["result"]["preset"] == "learning"
    trials = [t for t in client.get("/api/trials", params={"source": "virtual"}).json() if t["cohort_id"] == cohort]
    assert len(trials) == 2 and {t["task_kind"] for t in trials} == {"path", "target"}
    for t in trials:
        detail = client.get(f"/api/trials/{t['id']}").json()
        assert detail["params"]["seed"] == 5 and detail["params"]["cohort_id"] == cohort
        params = detail["params"]
        assert params["model"]["speed"] > 0 and params["preset"] == "learning"
        if params["task_index"] == 0:  # the first trial is the drawn person; the second a practised one
            assert "model_at_trial" not in params
        else:
            assert params["model_at_trial"]["reaction_time"] < params["model"]["reaction_time"]
            assert params["model_at_trial"]["speed"] > params["model"]["speed"] > 0
        npz = np.load(io.BytesIO(client.get(f"/api/trials/{t['id']}/samples.npz").content))
        arr = npz[npz.files[0]] if "samples" not in npz.files else npz["samples"]
        assert arr.shape == (detail["n_samples"], len(CHANNEL_NAMES))
        intent = arr[:, CHANNEL_NAMES.index("intent")]
        assert set(np.unique(intent)) <= {-1.0, 1.0} and (intent == 1).any()  # ground truth recorded
        csv = [x for x in client.get(f"/api/trials/{t['id']}/samples.csv").text.splitlines() if not x.startswith("#")]
        assert len(csv) == detail["n_samples"] + 1 and csv[0].startswith("t_sim [s]")


def test_fresh_store_starts_the_default_cohort_when_asked(tmp_path):
    """ACLAB_AUTO_COHORT=1 (make run) on an empty store: a default-cohort job is running at once."""
    env = {"ACLAB_OPERATOR_PASSWORD": PASSWORD, "ACLAB_AUTO_COHORT": "1"}
    # (neither server runs a trial: no waiting for their servo processes to warm up beside the cohort job)
    with (
        live_server(tmp_path, extra_env=env, wait_servo=False) as proc,
        httpx.Client(base_url=proc.base_url, timeout=30) as c,
    ):
        assert c.post("/api/auth/login", json={"password": PASSWORD}).status_code == 200
        jobs = c.get("/api/simulate").json()
        assert len(jobs) == 1 and jobs[0]["status"] in ("queued", "running")
        assert c.get(f"/api/simulate/{jobs[0]['id']}").json()["kind"] == "cohort"
    off = tmp_path / "off"
    off.mkdir()
    with (
        live_server(off, extra_env={"ACLAB_OPERATOR_PASSWORD": PASSWORD}, wait_servo=False) as proc,
        httpx.Client(base_url=proc.base_url, timeout=30) as c,
    ):  # without the variable: no job
        assert c.post("/api/auth/login", json={"password": PASSWORD}).status_code == 200
        assert c.get("/api/simulate").json() == []
