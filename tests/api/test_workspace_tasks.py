"""Workspace and tasks against a real server and SQLite file: CRUD, preview without saving, 422 with the
field path (a point outside the workspace names the point and the bound), 404, 409."""

from __future__ import annotations

import json

import pytest

from backend.db.sample_writer import write_trial
from bench.store_synthetic import synthetic_trial
from device.tasks import build_task, spec_from_dict, task_geometry_dict
from device.workspace import DEFAULT_WORKSPACE

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)

PATH = {
    "start": [-0.06, -0.03, 0.0],
    "end": [0.06, -0.03, 0.0],
    "n_middle": 3,
    "scale": 0.008,
    "n_obstacles": 2,
    "obstacle_radius": 0.004,
    "tube_radius": 0.001,
    "K": 500.0,
    "D": 0.5,
    "seed": 11,
}
TARGET = {
    "centre": [0.0, -0.0325],
    "n_targets": 4,
    "radius": 0.02,
    "d_helpful": 0.004,
    "d_not_helpful": 0.005,
    "K": 400.0,
    "D": 0.4,
    "seed": 12,
}


def _loc(r):
    assert r.status_code == 422, r.text
    return r.json()["detail"][0]["loc"], r.json()["detail"][0]["msg"]


def test_workspace_get_put_and_field_errors(op):
    ws = op.get("/api/workspace").json()
    assert ws == DEFAULT_WORKSPACE.to_dict()
    new = {**ws, "z_min": -0.025, "tau_max": [0.3, 0.32, 0.34]}
    r = op.put("/api/workspace", json=new)
    assert r.status_code == 200 and r.json()["tasks_outside"] == []
    assert op.get("/api/workspace").json() == new
    assert _loc(op.put("/api/workspace", json={**new, "x_max": -0.1}))[0] == ["body", "x_max"]
    loc, msg = _loc(op.put("/api/workspace", json={**new, "tau_max": [0.3, 5.0, 0.3]}))
    assert loc == ["body", "tau_max", 1] and "motor limit" in msg
    assert _loc(op.put("/api/workspace", json={**new, "y_min": "low"}))[0] == ["body", "y_min"]
    assert _loc(op.put("/api/workspace", json={k: v for k, v in new.items() if k != "z_max"}))[0] == ["body", "z_max"]
    assert op.get("/api/workspace").json() == new  # bad input stored nothing
    asked = op.put("/api/workspace", json={**new, "x_min": -0.085})  # saved tasks that would no longer fit
    assert asked.status_code == 409 and asked.json()["tasks_outside"] and "confirm" in asked.json()["detail"]
    assert op.get("/api/workspace").json() == new  # refused until confirmed: nothing stored
    shrunk = op.put("/api/workspace", params={"confirm": "true"}, json={**new, "x_min": -0.085})
    outside = shrunk.json()["tasks_outside"]
    assert shrunk.status_code == 200 and outside and all(o["field"] in ("start", "end") for o in outside)
    assert outside == asked.json()["tasks_outside"]
    assert all("x_min" in o["reason"] for o in outside)
    assert op.put("/api/workspace", json=DEFAULT_WORKSPACE.to_dict()).json()["tasks_outside"] == []


def test_preview_gives_the_geometry_of_device_tasks_without_saving(op):
    n_before = len(op.get("/api/tasks").json())
    for kind, spec in (("path", PATH), ("target", TARGET)):
        r = op.post("/api/tasks/preview", json={"kind": kind, "spec": spec})
        assert r.status_code == 200, r.text
        expected = task_geometry_dict(build_task(spec_from_dict(kind, spec), DEFAULT_WORKSPACE))
        assert r.json()["geometry"] == json.loads(json.dumps(expected))  # JSON floats are exact
        assert r.json()["spec"] == spec
    assert len(op.get("/api/tasks").json()) == n_before


def test_task_crud_and_kind_filter(op):
    r = op.post("/api/tasks", json={"kind": "path", "name": "  my path ", "spec": PATH})
    assert r.status_code == 201, r.text
    t = r.json()
    assert t["name"] == "my path" and t["spec"] == PATH and t["geometry"]["kind"] == "path"
    got = op.get(f"/api/tasks/{t['id']}").json()
    assert got["spec"] == PATH and got["geometry"]["path"] == t["geometry"]["path"]
    upd = op.put(
        f"/api/tasks/{t['id']}", json={"kind": "path", "name": "renamed", "spec": {**PATH, "tube_radius": 0.002}}
    ).json()
    assert upd["name"] == "renamed" and upd["geometry"]["tube_radius"] == 0.002
    kinds = {x["kind"] for x in op.get("/api/tasks", params={"kind": "target"}).json()}
    assert kinds == {"target"}
    assert t["id"] in [x["id"] for x in op.get("/api/tasks", params={"kind": "path"}).json()]
    assert _loc(op.get("/api/tasks", params={"kind": "circle"}))[0] == ["query", "kind"]
    assert op.delete(f"/api/tasks/{t['id']}").status_code == 204
    assert op.get(f"/api/tasks/{t['id']}").status_code == 404
    assert op.put(f"/api/tasks/{t['id']}", json={"kind": "path", "name": "x", "spec": PATH}).status_code == 404
    assert op.delete("/api/tasks/999999").status_code == 404


def test_a_spec_without_seed_gets_one_stored_so_the_geometry_never_changes(op):
    spec = {k: v for k, v in TARGET.items() if k != "seed"}
    t = op.post("/api/tasks", json={"kind": "target", "name": "seedless", "spec": spec}).json()
    assert isinstance(t["spec"]["seed"], int)
    assert op.get(f"/api/tasks/{t['id']}").json()["geometry"] == t["geometry"]
    op.delete(f"/api/tasks/{t['id']}")


@pytest.mark.parametrize(
    "kind,change,loc,words",
    [
        ("path", {"tube_radius": -0.001}, ["body", "spec", "tube_radius"], ""),
        ("path", {"obstacle_radius": "big"}, ["body", "spec", "obstacle_radius"], "number"),
        ("path", {"end": [0.2, -0.03, 0.0]}, ["body", "spec", "end"], "x_max"),
        ("path", {"start": [-0.06, -0.2, 0.0]}, ["body", "spec", "start"], "y_min"),
        ("path", {"n_middle": 2.5}, ["body", "spec", "n_middle"], "whole"),
        ("path", {"colour": "red"}, ["body", "spec", "colour"], "unknown"),
        ("target", {"radius": 0.3}, ["body", "spec", "radius"], ""),
        ("target", {"n_targets": 0}, ["body", "spec", "n_targets"], ""),
    ],
)
def test_bad_specs_are_422_naming_the_field(op, kind, change, loc, words):
    spec = {**(PATH if kind == "path" else TARGET), **change}
    for path in ("/api/tasks", "/api/tasks/preview"):
        got_loc, msg = _loc(
            op.post(
                path,
                json={"kind": kind, "name": "bad", "spec": spec}
                if path == "/api/tasks"
                else {"kind": kind, "spec": spec},
            )
        )
        assert got_loc == loc and words in msg


def test_missing_spec_field_and_bad_kind_and_name(op):
    spec = {k: v for k, v in PATH.items() if k != "K"}
    assert _loc(op.post("/api/tasks", json={"kind": "path", "name": "x", "spec": spec}))[0] == ["body", "spec", "K"]
    assert _loc(op.post("/api/tasks", json={"kind": "spiral", "name": "x", "spec": PATH}))[0] == ["body", "kind"]
    assert _loc(op.post("/api/tasks", json={"kind": "path", "name": "  ", "spec": PATH}))[0] == ["body", "name"]
    assert _loc(op.post("/api/tasks", json={"kind": "path", "name": "x", "spec": [1, 2]}))[0] == ["body", "spec"]


def test_deleting_a_task_used_by_a_trial_or_protocol_is_409(op, server):
    t = op.post("/api/tasks", json={"kind": "path", "name": "recorded", "spec": PATH}).json()
    write_trial(server.database_url, synthetic_trial(50), task_id=t["id"], source="mouse")
    r = op.delete(f"/api/tasks/{t['id']}")
    assert r.status_code == 409 and "1 trial" in r.json()["detail"]
    default = op.get("/api/protocols").json()[0]
    r = op.delete(f"/api/tasks/{default['task_ids'][0]}")
    assert r.status_code == 409 and "thesis-default" in r.json()["detail"]
    assert op.get(f"/api/tasks/{default['task_ids'][0]}").status_code == 200
