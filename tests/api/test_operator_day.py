"""The endpoints behind the operator's pages (issue 15), against a real server and SQLite file: session links
(absolute URL, QR code, revoke → 404), trial filters and pagination, a trial's traces, dataset preview and
build-time refusal (422 naming the field), unique dataset names (409), dataset and report deletion."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from tests.api.test_analysis import write_synthetic_store
from tests.support import live_server, operator_client


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-day")
    with live_server(data, wait_servo=False) as proc:  # no trial runs here
        store = write_synthetic_store(proc.database_url)
        with operator_client(proc.base_url) as client:
            yield client, store, proc


def _locs(r) -> list:
    return [d["loc"] for d in r.json()["detail"]]


# ---------------------------------------------------------------- sessions
def test_session_has_absolute_url_and_qr_code(api):
    client, store, proc = api
    protocol = client.get("/api/protocols").json()[0]["id"]
    subject = client.post("/api/subjects", json={"code": "DAY-1"}).json()["id"]
    s = client.post("/api/sessions", json={"subject_id": subject, "protocol_id": protocol}).json()
    assert s["url"] == proc.base_url + s["link"] and s["link"] == f"/s/{s['token']}"
    assert client.get(f"/api/sessions/{s['id']}").json()["url"] == s["url"]
    qr = client.get(f"/api/sessions/{s['id']}/qr.svg")
    assert qr.status_code == 200 and qr.headers["content-type"].startswith("image/svg+xml")
    assert qr.text.lstrip().startswith("<svg") and "<path" in qr.text
    # the QR code encodes the URL: segno's own matrix of the URL is the one drawn
    import segno

    assert (
        segno.make(s["url"], error="m")
        .svg_inline(scale=4, border=2, title=f"aclab session {s['id']}")
        .split("<path", 1)[1]
        .strip()
        == qr.text.split("<path", 1)[1].strip()
    )
    assert client.get("/api/sessions/999999/qr.svg").status_code == 404


def test_revoke_ends_the_link(api):
    client, _, proc = api
    protocol = client.get("/api/protocols").json()[0]["id"]
    subject = client.post("/api/subjects", json={"code": "DAY-2"}).json()["id"]
    s = client.post("/api/sessions", json={"subject_id": subject, "protocol_id": protocol}).json()
    with httpx.Client(base_url=proc.base_url) as subj:
        assert subj.get(f"/api/s/{s['token']}/session").status_code == 200  # works, grants the cookie
        assert subj.get("/api/auth/me").json()["session_id"] == s["id"]
        r = client.post(f"/api/sessions/{s['id']}/revoke")
        assert r.status_code == 200, r.text
        out = r.json()
        assert out["status"] == "revoked" and out["token"] is None and out["link"] is None and out["url"] is None
        assert subj.get(f"/api/s/{s['token']}/session").status_code == 404
        assert subj.get(s["link"]).status_code == 404
        assert subj.get("/api/auth/me").status_code == 401  # its subject cookie is gone
    assert client.post(f"/api/sessions/{s['id']}/revoke").status_code == 409
    assert client.post("/api/sessions/999999/revoke").status_code == 404
    assert client.get(f"/api/sessions/{s['id']}/qr.svg").status_code == 404
    assert client.post(f"/api/sessions/{s['id']}/start", json={}).status_code == 409  # nothing more runs
    listed = {x["id"]: x for x in client.get("/api/sessions").json()}
    assert listed[s["id"]]["status"] == "revoked"


# ---------------------------------------------------------------- trials
def test_trial_filters_and_pages(api):
    client, store, _ = api
    all_ = client.get("/api/trials").json()
    assert len(all_) == len(store["trial_ids"]) == 16
    sid = store["subject_ids"]["S02"]
    r = client.get("/api/trials", params={"subject_id": sid, "task_kind": "target", "source": "virtual"})
    assert r.headers["x-total-count"] == "2"
    assert {(t["subject_id"], t["task_kind"]) for t in r.json()} == {(sid, "target")}
    assert client.get("/api/trials", params={"source": "mouse"}).headers["x-total-count"] == "0"
    task_id_none = client.get("/api/trials", params={"task_id": 5})
    assert task_id_none.status_code == 200 and task_id_none.json() == []  # synthetic trials have no task row
    page1 = client.get("/api/trials", params={"limit": 5, "offset": 0})
    page4 = client.get("/api/trials", params={"limit": 5, "offset": 15})
    assert page1.headers["x-total-count"] == page4.headers["x-total-count"] == "16"
    assert [t["id"] for t in page1.json()] == [t["id"] for t in all_[:5]]
    assert [t["id"] for t in page4.json()] == [all_[15]["id"]]
    # the next page's address while there is one; following the links walks every trial once, in order
    walked, url = [], "/api/trials?limit=5&source=virtual"
    while url:
        r = client.get(url)
        walked += [t["id"] for t in r.json()]
        link = r.headers.get("link")
        assert (link is None) == (len(walked) == 16), (len(walked), link)
        url = link and link.split(">")[0].lstrip("<")
    assert walked == [t["id"] for t in all_] and "link" not in page4.headers
    assert "offset=5" in page1.headers["link"] and "limit=5" in page1.headers["link"]
    from backend.limits import MAX_PAGE, PAGE

    assert client.get("/api/trials", params={"limit": MAX_PAGE + 1}).status_code == 422  # bounded page
    spec = client.get("/openapi.json").json()["paths"]["/api/trials"]["get"]["parameters"]
    limit = next(p for p in spec if p["name"] == "limit")["schema"]
    assert (limit["default"], limit["maximum"]) == (PAGE, MAX_PAGE)  # paged by default, documented
    for params, loc in (
        ({"source": "imported!"}, ["query", "source"]),
        ({"status": "done"}, ["query", "status"]),
        ({"subject_id": "x"}, ["query", "subject_id"]),
        ({"subject_id": 0}, ["query", "subject_id"]),
        ({"limit": 0}, ["query", "limit"]),
        ({"offset": -1}, ["query", "offset"]),
        ({"task_kind": "circle"}, ["query", "task_kind"]),
    ):
        r = client.get("/api/trials", params=params)
        assert r.status_code == 422 and loc in _locs(r), (params, r.text)


def test_trial_trace_matches_the_samples(api):
    client, store, _ = api
    tid = store["trial_ids"][0]
    tr = client.get(f"/api/trials/{tid}/trace", params={"points": 500}).json()
    import io

    z = np.load(io.BytesIO(client.get(f"/api/trials/{tid}/samples.npz").content))
    names = list(z.keys())
    a = z[names[0]] if len(names) == 1 else None
    n = tr["n_samples"]
    assert tr["step"] == -(-n // 500) and len(tr["t"]) == len(range(0, n, tr["step"]))
    csv = [x for x in client.get(f"/api/trials/{tid}/samples.csv").text.splitlines() if not x.startswith("#")]
    header = csv[0].split(",")
    rows = np.array([[float(v) for v in line.split(",")] for line in csv[1 :: tr["step"]]])
    col = {h.split(" [")[0]: i for i, h in enumerate(header)}
    f = np.linalg.norm(rows[:, [col["fx"], col["fy"], col["fz"]]], axis=1)
    assert np.allclose(tr["f"], f) and np.allclose(tr["x"], rows[:, col["x"]])
    assert np.allclose(tr["penetration"], rows[:, col["penetration"]]) and np.allclose(tr["hy"], rows[:, col["hy"]])
    assert tr["geometry"]["kind"] == "path" and len(tr["geometry"]["obstacles"]) > 0
    assert a is None or a.shape[0] == n
    assert client.get("/api/trials/999999/trace").status_code == 404
    r = client.get(f"/api/trials/{tid}/trace", params={"points": 5})
    assert r.status_code == 422 and ["query", "points"] in _locs(r)


# ---------------------------------------------------------------- datasets
def test_preview_counts_per_class_per_kind(api):
    client, store, _ = api
    r = client.post("/api/datasets/preview", json={"source": "virtual", "task_kind": "both"})
    assert r.status_code == 200, r.text
    p = r.json()
    for kind in ("path", "target"):
        got = p["kinds"][kind]
        assert got["trials"] == 8
        assert got["intentional"] == store["expected"][kind]["intentional"]
        assert got["unintentional"] == store["expected"][kind]["unintentional"]
    assert p["can_train"] and p["problems"] == []
    assert client.get("/api/datasets").json() == []  # nothing was built


def test_source_is_required_and_never_mixed(api):
    client, _, _ = api
    r = client.post("/api/datasets", json={"task_kind": "path"})
    assert r.status_code == 422 and ["body", "source"] in _locs(r)
    r = client.post("/api/datasets", json={"task_kind": "path", "source": "any"})
    assert r.status_code == 422 and ["body", "source"] in _locs(r)
    r = client.post("/api/datasets", json={"task_kind": "path", "source": "mouse"})  # no mouse trials
    assert r.status_code == 422 and ["body", "task_kind"] in _locs(r)
    assert "no completed path-following trials" in r.json()["detail"][0]["msg"]


def test_a_dataset_that_cannot_train_is_refused_at_build_time(api):
    client, _, _ = api
    # labeller margin 0: the detours run at R_o + 0.5 mm, so no path segment is labelled intentional
    body = {"task_kind": "path", "source": "virtual", "subjects": ["S01", "S02"], "label_margin": 0.0}
    p = client.post("/api/datasets/preview", json=body).json()
    assert p["kinds"]["path"]["intentional"] == 0 and not p["can_train"]
    r = client.post("/api/datasets", json=body)
    assert r.status_code == 422, r.text
    (d,) = r.json()["detail"]
    assert d["loc"] == ["body", "subjects"] and "0 intentional" in d["msg"] and "≥ 4 of each class" in d["msg"]
    r = client.post(
        "/api/datasets", json={"task_kind": "path", "source": "virtual", "subjects": ["S01"], "method": "subject"}
    )
    assert r.status_code == 422 and _locs(r) == [["body", "method"]]
    r = client.post("/api/datasets", json={"source": "virtual", "subjects": ["nobody"]})
    assert r.status_code == 422 and _locs(r) == [["body", "subjects"]]
    for hostile, loc in (
        ({"source": "virtual", "subjects": ["S01"] * 10001}, ["body", "subjects"]),
        ({"source": "virtual", "trial_ids": list(range(100001))}, ["body", "trial_ids"]),
        ({"source": "virtual", "label_margin": "1e999"}, ["body", "label_margin"]),
        ({"source": "virtual", "unknown": 1}, ["body", "unknown"]),
    ):
        r = client.post("/api/datasets/preview", json=hostile)
        assert r.status_code == 422 and loc in _locs(r), (loc, r.text[:300])
    assert client.get("/api/datasets").json() == []


def test_names_are_unique_and_datasets_delete(api):
    from tests.api.test_analysis import wait_job

    client, _, _ = api
    body = {"task_kind": "path", "source": "virtual", "name": "pilot"}
    r = client.post("/api/datasets", json=body)
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["job_id"])
    assert job["status"] == "done", job["error"]
    (d,) = job["result"]["datasets"]
    assert client.get(f"/api/datasets/{d['id']}").json()["name"] == "pilot"
    r = client.post("/api/datasets", json=body)
    assert r.status_code == 409 and _locs(r) == [["body", "name"]]
    r = client.post("/api/datasets", json={**body, "task_kind": "both"})  # "pilot, path" is free
    assert r.status_code == 202
    job = wait_job(client, r.json()["job_id"])
    names = sorted(client.get(f"/api/datasets/{x['id']}").json()["name"] for x in job["result"]["datasets"])
    assert names == ["pilot, path", "pilot, target"]
    n = len(client.get("/api/datasets").json())
    assert client.delete(f"/api/datasets/{d['id']}").status_code == 204
    assert client.get(f"/api/datasets/{d['id']}").status_code == 404
    assert len(client.get("/api/datasets").json()) == n - 1
    assert client.delete(f"/api/datasets/{d['id']}").status_code == 404
    assert client.delete("/api/reports/999999").status_code == 404
