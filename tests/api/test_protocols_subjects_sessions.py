"""Protocols, subjects and sessions against a real server: CRUD, the default protocol, 422 field paths,
codes not names, 404/409."""

from __future__ import annotations

from backend.db.sample_writer import write_trial
from bench.store_synthetic import synthetic_trial
from device.default_protocol import DEFAULT_PROTOCOL
from device.tasks import spec_kind, spec_to_dict

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)


def _loc(r):
    assert r.status_code == 422, r.text
    return r.json()["detail"][0]["loc"]


def test_default_protocol_is_the_twenty_tasks_of_device_tasks_in_order(op):
    protos = op.get("/api/protocols").json()
    assert [p["name"] for p in protos] == ["thesis-default"]
    tasks = [op.get(f"/api/tasks/{i}").json() for i in protos[0]["task_ids"]]
    assert [t["kind"] for t in tasks] == ["path"] * 10 + ["target"] * 10
    assert [t["kind"] for t in tasks] == [spec_kind(s) for s in DEFAULT_PROTOCOL]
    assert [t["spec"] for t in tasks] == [spec_to_dict(s) for s in DEFAULT_PROTOCOL]
    assert all(t["geometry"] is not None for t in tasks)


def test_protocol_crud_keeps_order_and_refuses_unknown_tasks(op):
    ids = op.get("/api/protocols").json()[0]["task_ids"]
    order = [ids[12], ids[3], ids[0]]
    p = op.post("/api/protocols", json={"name": "short", "task_ids": order}).json()
    assert p["task_ids"] == order
    p2 = op.put(f"/api/protocols/{p['id']}", json={"name": "short-2", "task_ids": order[::-1] + [ids[5]]})
    assert p2.status_code == 200 and p2.json()["task_ids"] == order[::-1] + [ids[5]]
    assert op.get(f"/api/protocols/{p['id']}").json()["name"] == "short-2"
    assert _loc(op.post("/api/protocols", json={"name": "bad", "task_ids": [ids[0], 999999]})) == [
        "body",
        "task_ids",
        1,
    ]
    assert _loc(op.post("/api/protocols", json={"name": "short-2", "task_ids": [ids[0]]})) == ["body", "name"]
    r = op.post("/api/protocols", json={"name": "empty", "task_ids": []})  # a subject would be told "complete"
    assert _loc(r) == ["body", "task_ids"] and "at least one task" in r.json()["detail"][0]["msg"]
    assert _loc(op.put(f"/api/protocols/{p['id']}", json={"name": "short-2", "task_ids": []})) == ["body", "task_ids"]
    assert _loc(op.post("/api/protocols", json={"name": "x", "task_ids": ["a"]})) == ["body", "task_ids", 0]
    assert op.get(f"/api/protocols/{p['id']}").json()["task_ids"] == order[::-1] + [ids[5]]
    assert op.delete(f"/api/protocols/{p['id']}").status_code == 204
    assert op.get(f"/api/protocols/{p['id']}").status_code == 404


def test_subject_crud_code_only(op):
    r = op.post(
        "/api/subjects", json={"code": "S01", "age_band": "20-30", "handedness": "right", "notes": "elbow on the table"}
    )
    assert r.status_code == 201
    s = r.json()
    assert (s["code"], s["handedness"], s["age_band"]) == ("S01", "right", "20-30")
    assert op.get(f"/api/subjects/{s['id']}").json()["notes"] == "elbow on the table"
    assert _loc(op.post("/api/subjects", json={"code": "S02", "name": "Mario Rossi"})) == ["body", "name"]
    assert _loc(op.post("/api/subjects", json={"code": "S01"})) == ["body", "code"]  # taken
    assert _loc(op.post("/api/subjects", json={"code": "has space"})) == ["body", "code"]
    assert _loc(op.post("/api/subjects", json={"code": "S03", "handedness": "both"})) == ["body", "handedness"]
    u = op.put(f"/api/subjects/{s['id']}", json={"code": "S01", "handedness": "left"}).json()
    assert u["handedness"] == "left" and u["age_band"] is None
    assert s["id"] in [x["id"] for x in op.get("/api/subjects").json()]
    assert op.get("/api/subjects/999999").status_code == 404
    tmp = op.post("/api/subjects", json={"code": "S-DEL"}).json()
    assert op.delete(f"/api/subjects/{tmp['id']}").status_code == 204
    assert op.get(f"/api/subjects/{tmp['id']}").status_code == 404


def test_sessions_create_list_and_protect_their_subject_and_protocol(op, server):
    subj = op.post("/api/subjects", json={"code": "SESS-1"}).json()
    proto = op.get("/api/protocols").json()[0]
    r = op.post("/api/sessions", json={"subject_id": subj["id"], "protocol_id": proto["id"]})
    assert r.status_code == 201
    x = r.json()
    assert x["status"] == "created" and x["position"] == {"next_index": 0} and x["link"] == f"/s/{x['token']}"
    assert len(x["token"]) >= 24
    assert op.get(f"/api/sessions/{x['id']}").json()["token"] == x["token"]
    assert [y["id"] for y in op.get("/api/sessions", params={"subject_id": subj["id"]}).json()] == [x["id"]]
    assert _loc(op.post("/api/sessions", json={"subject_id": 999999, "protocol_id": proto["id"]})) == [
        "body",
        "subject_id",
    ]
    assert _loc(op.post("/api/sessions", json={"subject_id": subj["id"], "protocol_id": 999999})) == [
        "body",
        "protocol_id",
    ]
    assert op.get("/api/sessions/999999").status_code == 404
    assert op.delete(f"/api/subjects/{subj['id']}").status_code == 409  # has a session
    assert op.delete(f"/api/protocols/{proto['id']}").status_code == 409  # used by a session
    other = op.post("/api/subjects", json={"code": "TRIAL-1"}).json()
    write_trial(
        server.database_url, synthetic_trial(20), task_id=proto["task_ids"][0], source="mouse", subject_id=other["id"]
    )
    r = op.delete(f"/api/subjects/{other['id']}")
    assert r.status_code == 409 and "1 trial" in r.json()["detail"]
