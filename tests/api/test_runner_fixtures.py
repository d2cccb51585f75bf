"""Shared set-up for the runner's API, browser and kill -9 tests (no tests here): short custom tasks, a
protocol, a subject and a session, made through the real API as the operator."""

from __future__ import annotations

import uuid

PATH_SPEC = dict(
    start=[-0.02, -0.03, 0.0],
    end=[0.02, -0.03, 0.0],
    n_middle=1,
    scale=0.0,
    n_obstacles=0,
    obstacle_radius=0.004,
    tube_radius=0.002,
    K=500.0,
    D=0.5,
    seed=1,
)
LONG_PATH = dict(PATH_SPEC, start=[-0.07, -0.03, 0.0], end=[0.07, -0.03, 0.0])  # 140 mm straight, no obstacles
TARGET_SPEC = dict(
    centre=[0.0, -0.0325], n_targets=2, radius=0.015, d_helpful=0.004, d_not_helpful=0.004, K=500.0, D=0.5, seed=3
)


def make_session(op, kinds=("path", "target"), path_spec=None, target_spec=None) -> dict:
    """Tasks of the given kinds in order, a protocol of them, a new subject and its session (dict with token)."""
    tag = uuid.uuid4().hex[:8]
    ids = []
    for i, kind in enumerate(kinds):
        spec = dict(path_spec or PATH_SPEC) if kind == "path" else dict(target_spec or TARGET_SPEC)
        r = op.post("/api/tasks", json={"kind": kind, "name": f"{kind}-{tag}-{i}", "spec": spec})
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    r = op.post("/api/protocols", json={"name": f"runner-{tag}", "task_ids": ids})
    assert r.status_code == 201, r.text
    proto = r.json()["id"]
    r = op.post("/api/subjects", json={"code": f"S{tag}"})
    assert r.status_code == 201, r.text
    r = op.post("/api/sessions", json={"subject_id": r.json()["id"], "protocol_id": proto})
    assert r.status_code == 201, r.text
    return r.json()
