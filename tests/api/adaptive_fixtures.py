"""Stored models for the live-recognition tests (API and browser; no tests here), written straight into a
server's store: a force baseline trained on two short virtual path trials with its validation half (so Γ
comes from it), and a target-kind one (for the wrong-task-kind refusal); the scripted subject hand that
drives a live trial over the pointer websocket (`drive_pointer`, also used by bench/bench_adaptive_live.py)."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable

import websockets

from backend.analysis.datasets_store import load_dataset, save_dataset, save_fitted_model
from backend.analysis.segments_store import segment_trial
from backend.db.engine import Store
from backend.db.sample_writer import write_trial
from device.default_protocol import DEFAULT_PROTOCOL
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, population
from models.baseline import ForceBaseline
from models.datasets import make_dataset
from tests.api.test_runner_api import cookie_header, subject_client
from tests.api.test_runner_fixtures import make_session
from tests.unit.synthetic_segments import synthetic_segments


def adaptive_models(url: str) -> dict:
    """{"path": model id, "target": model id, "dataset": the path model's dataset id} in the store at `url`."""
    subject = draw_subjects(1, 5, population("novice"))[0]
    segs = []
    for j in (0, 1):
        samples, meta = simulate_trial(subject, DEFAULT_PROTOCOL[j], 5, j, max_trial_s=6.0)
        segs += segment_trial(
            Store(url), write_trial(url, samples, task_snapshot={"kind": "path", "spec": meta["task_spec"]})
        )
    ds_id = save_dataset(Store(url), make_dataset(segs, "path", seed=0))
    _, train, _ = load_dataset(Store(url), ds_id)
    clf = ForceBaseline().fit(train)
    clf.set_dataset(ds_id)
    clf.metadata["dataset_kind"] = "path"
    target = ForceBaseline().fit(synthetic_segments(3, kind="target"))
    target.metadata["dataset_kind"] = "target"
    return {
        "path": save_fitted_model(Store(url), clf, ds_id),
        "target": save_fitted_model(Store(url), target),
        "dataset": ds_id,
    }


async def drive_pointer(
    base: str, sess: dict, cookie: str, hand: Callable[[float], tuple[float, float]], seconds: float
) -> list[dict]:
    """The subject's pointer at hand(t) (m, t in s since the start) every 10 ms for `seconds`, then its socket
    closes (the trial is interrupted); returns the tip messages seen meanwhile."""
    url = base.replace("http://", "ws://") + f"/ws/s/{sess['token']}/pointer"
    seen = []
    async with websockets.connect(url, additional_headers={"Cookie": cookie}) as w:
        t0, seq = time.monotonic(), 0
        while (t := time.monotonic() - t0) < seconds:
            await w.send(json.dumps({"type": "pointer", "samples": [[seq, 1000.0 + seq, *hand(t)]]}))
            seq += 1
            await asyncio.sleep(0.01)
            try:
                while True:
                    m = json.loads(await asyncio.wait_for(w.recv(), 0.001))
                    if m.get("type") == "tip":
                        seen.append(m)
                        await w.send(json.dumps({"type": "ack", "k": m["k"]}))  # latest-only: take the next
            except TimeoutError:
                pass
    return seen


def run_live_trial(server, op, adaptive: dict | None, hand: Callable[[float], tuple[float, float]], seconds: float):
    """One live mouse trial on a new one-path-item session: `adaptive` attached to the item (None: a fixed
    trial), the subject's pointer at hand(t) for `seconds`; returns (trial id, the attached setting or None,
    the trial's real-time figures as the servo process published them at its end)."""
    sess = make_session(op, kinds=("path",))
    setting = None
    if adaptive is not None:
        r = op.put(f"/api/protocols/{sess['protocol_id']}/items/0/adaptive", json=adaptive)
        assert r.status_code == 200, r.text
        setting = r.json()["adaptive"][0]
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    with subject_client(server.base_url, sess) as subj:
        subj.post(f"/api/s/{sess['token']}/begin")
        r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
        assert r.status_code == 200 and r.json()["state"] == "running", r.text
        asyncio.run(drive_pointer(server.base_url, sess, cookie_header(subj), hand, seconds))
    deadline = time.monotonic() + 20
    while (st := op.get(f"/api/runner/sessions/{sess['id']}").json())["state"] == "running":
        assert time.monotonic() < deadline, st
        time.sleep(0.1)
    op.post(f"/api/sessions/{sess['id']}/abort")
    return st["last_trial"]["id"], setting, st["last_trial"]["figures"]
