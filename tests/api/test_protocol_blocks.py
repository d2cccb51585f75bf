"""Counterbalanced fixed/adaptive blocks of a live protocol (issue 17 §3) against a real server and SQLite:
PUT /api/protocols/{id}/blocks refuses a protocol without live recognition (422 naming counterbalance), an
unknown one (404) and hostile bodies (422 with the field path, nothing stored); the sessions of four
subjects get the two orders twice each (the k-th subject ORDERS[(k + protocol id) mod 2]) and run the
items in a fixed then an adaptive block or the reverse; a subject's second session, and the session as a
restarted server loads it, keep the order; a trial in each block records its block, and only the adaptive
one has recogniser channels."""

from __future__ import annotations

import asyncio
import time
import uuid
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import pytest

from backend.db import Database
from backend.runner.store_link import load_session
from models.adaptive_study import ORDERS
from tests.api.adaptive_fixtures import adaptive_models, drive_pointer
from tests.api.test_runner_api import cookie_header, subject_client
from tests.api.test_runner_fixtures import make_session

SETTING = {"model_id": None, "sp": 0.9, "policy": "yield", "policy_params": {"floor": 0.2, "ramp": 0.05}}


@pytest.fixture(scope="module")
def models(server):
    return adaptive_models(server.database_url)


def _attach(op, protocol_id, models, position=0):
    r = op.put(f"/api/protocols/{protocol_id}/items/{position}/adaptive", json={**SETTING, "model_id": models["path"]})
    assert r.status_code == 200, r.text


def _blocks(op, protocol_id, body):
    return op.put(f"/api/protocols/{protocol_id}/blocks", json=body)


def _new_session(op, protocol_id, subject_id=None):
    if subject_id is None:
        r = op.post("/api/subjects", json={"code": f"B{uuid.uuid4().hex[:8]}"})
        assert r.status_code == 201, r.text
        subject_id = r.json()["id"]
    r = op.post("/api/sessions", json={"subject_id": subject_id, "protocol_id": protocol_id})
    assert r.status_code == 201, r.text
    return r.json()


def _run(op, session_id):
    """The session's run of items as the console gets it: (position, block, adaptive) each."""
    r = op.get(f"/api/runner/sessions/{session_id}")
    assert r.status_code == 200, r.text
    return r.json(), [(it["position"], it["block"], it["adaptive"]) for it in r.json()["items"]]


def test_refusals_name_the_field_and_store_nothing(server, op, models):
    sess = make_session(op, kinds=("path",))
    pid = sess["protocol_id"]
    r = _blocks(op, pid, {"counterbalance": True})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "counterbalance"], r.text
    assert "no item with live recognition" in r.text
    assert _blocks(op, 999999, {"counterbalance": True}).status_code == 404
    assert op.delete("/api/protocols/999999/blocks").status_code == 404
    _attach(op, pid, models)
    for body, loc in [
        ({"counterbalance": "yes"}, ["body", "counterbalance"]),
        ({"counterbalance": 1}, ["body", "counterbalance"]),
        ({"counterbalance": None}, ["body", "counterbalance"]),
        ({}, ["body", "counterbalance"]),
        ({"counterbalance": True, "colour": 1}, ["body", "colour"]),
        ([True], ["body"]),
    ]:
        r = _blocks(op, pid, body)
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == loc, (body, r.text)
    assert op.get(f"/api/protocols/{pid}").json()["counterbalance"] is False
    assert _new_session(op, pid)["block_order"] is None
    # the same session's run is the protocol's items once
    assert _run(op, sess["id"])[1] == [(0, None, True)]


def test_four_subjects_get_balanced_orders_kept_by_later_sessions(server, op, models):
    sess = make_session(op, kinds=("path", "target"))
    pid = sess["protocol_id"]
    _attach(op, pid, models, position=0)  # the target item stays fixed in both blocks
    r = _blocks(op, pid, {"counterbalance": True})
    assert r.status_code == 200 and r.json()["counterbalance"] is True, r.text
    assert sess["block_order"] is None  # created before the blocks: its items once
    new = [_new_session(op, pid) for _ in range(4)]
    orders = [x["block_order"] for x in new]
    assert orders == [ORDERS[(k + pid) % 2] for k in range(4)]
    assert Counter(orders) == {ORDERS[0]: 2, ORDERS[1]: 2}
    for x in new:
        st, run = _run(op, x["id"])
        first, second = x["block_order"].split("-")
        assert run == [(0, first, first == "adaptive"), (1, first, False), (0, second, second == "adaptive"),
                       (1, second, False)]  # fmt: skip
        assert st["block_order"] == x["block_order"] and st["block"] == first and st["progress"]["total"] == 4
        if x is not new[0]:
            assert op.post(f"/api/sessions/{x['id']}/abort").status_code == 200  # (a server runs ≤ 8 live)
    # a subject's second session keeps its order and does not count as a new subject
    again = _new_session(op, pid, subject_id=new[1]["subject_id"])
    assert again["block_order"] == orders[1]
    assert _new_session(op, pid)["block_order"] == ORDERS[(4 + pid) % 2]
    # started, and loaded from the store as a restarted server does: the same order and run
    assert op.post(f"/api/sessions/{new[0]['id']}/start", json={"rest_s": 1}).status_code == 200
    rec = load_session(Database(server.database_url), new[0]["id"])
    assert rec.block_order == orders[0]
    assert [(it.position, it.block, bool(it.adaptive)) for it in rec.items] == _run(op, new[0]["id"])[1]
    assert op.get(f"/api/sessions/{new[0]['id']}").json()["block_order"] == orders[0]
    assert op.get(f"/api/s/{new[0]['token']}/session").json()["n_tasks"] == 4  # the subject's view: both blocks
    assert op.post(f"/api/sessions/{new[0]['id']}/abort").status_code == 200
    # the setting follows the adaptive settings: kept by a PUT that keeps one, cleared with the last one
    tids = op.get(f"/api/protocols/{pid}").json()["task_ids"]
    body = {"name": f"blocks-{uuid.uuid4().hex[:6]}", "task_ids": tids}
    assert op.put(f"/api/protocols/{pid}", json=body).json()["counterbalance"] is True
    swapped = op.put(f"/api/protocols/{pid}", json={**body, "task_ids": tids[::-1]}).json()
    assert swapped["adaptive"] == [None, None] and swapped["counterbalance"] is False
    _attach(op, pid, models, position=1)
    assert _blocks(op, pid, {"counterbalance": True}).json()["counterbalance"] is True
    assert op.delete(f"/api/protocols/{pid}/items/1/adaptive").json()["counterbalance"] is False
    _attach(op, pid, models, position=1)
    assert _blocks(op, pid, {"counterbalance": True}).status_code == 200
    assert op.delete(f"/api/protocols/{pid}/blocks").json()["counterbalance"] is False
    assert _new_session(op, pid)["block_order"] is None
    assert op.get(f"/api/sessions/{new[2]['id']}").json()["block_order"] == orders[2]  # existing ones keep it


def test_sessions_created_at_the_same_time_still_get_balanced_orders(server, op, models):
    pid = make_session(op, kinds=("path",))["protocol_id"]
    _attach(op, pid, models)
    assert _blocks(op, pid, {"counterbalance": True}).status_code == 200
    subjects = [op.post("/api/subjects", json={"code": f"C{uuid.uuid4().hex[:8]}"}).json()["id"] for _ in range(6)]
    with ThreadPoolExecutor(6) as ex:  # six creations racing: each counts the subjects before it under a lock
        new = list(ex.map(lambda sid: _new_session(op, pid, subject_id=sid), subjects))
    assert Counter(x["block_order"] for x in new) == {ORDERS[0]: 3, ORDERS[1]: 3}
    by_id = [x["block_order"] for x in sorted(new, key=lambda x: x["id"])]
    assert by_id == [ORDERS[(k + pid) % 2] for k in range(6)]  # the k-th created gets the k-th order
    for x in new:
        assert op.post(f"/api/sessions/{x['id']}/abort").status_code == 200


def _trial(op, base, sess, hand, seconds):
    """One trial of the session's current item, the pointer at hand(t) for `seconds`; its id and end state."""
    with subject_client(base, sess) as subj:
        assert subj.post(f"/api/s/{sess['token']}/begin").status_code == 200
        r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
        assert r.status_code == 200 and r.json()["state"] == "running", r.text
        trial_id = r.json()["trial_id"]
        asyncio.run(drive_pointer(base, sess, cookie_header(subj), hand, seconds))
    deadline = time.monotonic() + 20
    while (st := op.get(f"/api/runner/sessions/{sess['id']}").json())["state"] == "running":
        assert time.monotonic() < deadline, st
        time.sleep(0.1)
    return trial_id, st


def test_a_trial_in_each_block_records_its_block_and_only_the_adaptive_one_its_channels(server, op, models):
    pid = make_session(op, kinds=("path",))["protocol_id"]
    _attach(op, pid, models)
    assert _blocks(op, pid, {"counterbalance": True}).status_code == 200
    sess = _new_session(op, pid)
    order = sess["block_order"]
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    # block 1: the hand glides along the path (−20 mm → +25 mm at y = −30 mm) and the trial completes
    first, st = _trial(op, server.base_url, sess, lambda t: (-0.02 + 0.045 * min(1.0, t / 1.2), -0.03), 2.2)
    assert st["last_trial"]["status"] == "completed" and st["state"] == "instructions", st
    assert st["block"] == order.split("-")[1] and st["progress"]["index"] == 1
    # block 2: a 4 mm push out of the tube, then the page closes (the trial is interrupted)
    second, _ = _trial(op, server.base_url, sess, lambda t: (-0.015, -0.024), 1.5)
    trials = {tid: op.get(f"/api/trials/{tid}").json()["params"] for tid in (first, second)}
    assert [trials[first]["block"], trials[second]["block"]] == order.split("-")
    assert all(p["block_order"] == order and p["protocol_index"] == 0 for p in trials.values())
    fixed, adaptive = (first, second) if order == ORDERS[0] else (second, first)
    assert "adaptive" not in trials[fixed] and trials[adaptive]["adaptive"]["model_id"] == models["path"]
    assert op.get(f"/api/trials/{fixed}/adaptive").status_code == 404
    r = op.get(f"/api/trials/{adaptive}/adaptive")
    assert r.status_code == 200 and r.json()["n"] > 100, r.text
    op.post(f"/api/sessions/{sess['id']}/abort")
