"""Live recognition in a mouse trial against a real server (issue 17 §1): a force-baseline model with a stored
validation half is attached to a path item, a short trial pushes out of the tube, and the channels the servo
process stored equal the offline replay of the trial's recorded rows (scaled=True) to 1e-9, under yield and
under modulate (with the calibrator computed at attach time); the attach
refusals (unknown model, another task kind, bad Sp / policy parameters) come before any session starts."""

from __future__ import annotations

import asyncio
import json
import time

import numpy as np
import pytest
import websockets
from sqlalchemy.orm import Session

from backend.analysis.datasets_store import save_fitted_model
from backend.analysis.replay import resolve_model
from backend.db.engine import Store, get_engine
from backend.db.models import FittedModel
from backend.db.samples import read_samples
from device.adaptation import make_policy
from models.baseline import ForceBaseline
from models.intent_probability import IntentCalibrator
from models.replay import CHANNELS, replay
from tests.api.adaptive_fixtures import adaptive_models, drive_pointer, run_live_trial
from tests.api.test_runner_api import cookie_header, subject_client, ws_url
from tests.api.test_runner_fixtures import make_session
from tests.unit.synthetic_segments import synthetic_segments


@pytest.fixture(scope="module")
def models(server):
    return adaptive_models(server.database_url)


def _attach(op, sess, body, position=0):
    return op.put(f"/api/protocols/{sess['protocol_id']}/items/{position}/adaptive", json=body)


def _loc(r):
    return r.json()["detail"][0]["loc"]


def test_attach_refusals_name_the_field_before_any_session_starts(server, op, models):
    sess = make_session(op, kinds=("path",))
    r = _attach(op, sess, {"model_id": 999999})
    assert r.status_code == 422 and _loc(r) == ["body", "model_id"] and "no fitted model 999999" in r.text
    r = _attach(op, sess, {"model_id": models["target"]})
    assert r.status_code == 422 and _loc(r) == ["body", "model_id"] and "target segments" in r.text
    for body, loc in [
        ({"model_id": models["path"], "sp": 1.5}, ["body", "sp"]),
        ({"model_id": models["path"], "policy": "wobble"}, ["body", "policy"]),
        ({"model_id": models["path"], "policy_params": {"floor": 2.0}}, ["body", "policy_params", "floor"]),
        ({"model_id": models["path"], "colour": 1}, ["body", "colour"]),
        ({"model_id": models["path"], "period": 0}, ["body", "period"]),
        ({"model_id": models["path"], "policy_params": {"hard": [0.5]}}, ["body", "policy_params", "hard"]),
    ]:
        r = _attach(op, sess, body)
        assert r.status_code == 422 and _loc(r) == loc, (body, r.text)
    assert _attach(op, sess, {"model_id": models["path"]}, position=3).status_code == 404
    proto = op.get(f"/api/protocols/{sess['protocol_id']}").json()
    assert proto["adaptive"] == [None]  # nothing was attached by a refused request
    assert op.get(f"/api/sessions/{sess['id']}").json()["status"] == "created"


def test_a_model_deleted_after_attaching_refuses_the_session_start(server, op, models):
    """Attached, then gone from the store (no API deletes models: the store's own rows are removed): the
    operator's start is refused with 409 naming the item and model_id, and the session stays unstarted."""
    url = server.database_url
    clf = ForceBaseline().fit(synthetic_segments(3, kind="path"))
    clf.metadata["dataset_kind"] = "path"
    clf.set_dataset(models["dataset"])
    doomed = save_fitted_model(Store(url), clf, models["dataset"])
    sess = make_session(op, kinds=("path",))
    assert _attach(op, sess, {"model_id": doomed}).status_code == 200
    with Session(get_engine(url)) as s, s.begin():
        s.delete(s.get(FittedModel, doomed))
    r = op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1})
    assert r.status_code == 409 and "protocol item 0" in r.text and f"model_id: no fitted model {doomed}" in r.text
    assert op.get(f"/api/sessions/{sess['id']}").json()["status"] == "created"
    assert op.delete(f"/api/protocols/{sess['protocol_id']}/items/0/adaptive").json()["adaptive"] == [None]
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200  # fixed now
    assert op.post(f"/api/sessions/{sess['id']}/abort").status_code == 200


async def _push_and_watch(base, sess, subject_cookie, operator_cookie):
    """The push (4 mm beyond the 2 mm tube) while the operator's live socket listens."""

    async def operator():
        await asyncio.sleep(0.3)
        url = ws_url(base, f"/ws/sessions/{sess['id']}/live")
        async with websockets.connect(url, additional_headers={"Cookie": operator_cookie}) as w:
            return [json.loads(await w.recv()) for _ in range(25)]

    return await asyncio.gather(drive_pointer(base, sess, subject_cookie, lambda t: (-0.015, -0.024), 2.0), operator())


def test_a_live_adaptive_trial_stores_channels_equal_to_its_replay(server, op, models):
    sess = make_session(op, kinds=("path",))
    body = {"model_id": models["path"], "sp": 0.9, "policy": "yield", "policy_params": {"floor": 0.2, "ramp": 0.05}}
    r = _attach(op, sess, body)
    assert r.status_code == 200, r.text
    setting = r.json()["adaptive"][0]
    assert setting["model_id"] == models["path"] and setting["gamma"] is not None, setting  # finite Γ
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    with subject_client(server.base_url, sess) as subj:
        subj.post(f"/api/s/{sess['token']}/begin")
        r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
        assert r.status_code == 200 and r.json()["state"] == "running", r.text
        _, live_msgs = asyncio.run(_push_and_watch(server.base_url, sess, cookie_header(subj), cookie_header(op)))
    deadline = time.monotonic() + 20
    while (st := op.get(f"/api/runner/sessions/{sess['id']}").json())["state"] == "running":
        assert time.monotonic() < deadline, st
        time.sleep(0.1)
    trial_id = st["last_trial"]["id"]
    # the console's live stream carries the recogniser (columns named in each message), Γ the attached one
    rec = [row for m in live_msgs for row in m["recognition"]]
    c = {n: i for i, n in enumerate(live_msgs[0]["columns"]["recognition"])}
    assert rec and all(row[c["gamma"]] == pytest.approx(setting["gamma"]) for row in rec)
    assert any(row[c["decision"]] == 1 for row in rec) and min(row[c["scale"]] for row in rec) < 1.0
    trial = op.get(f"/api/trials/{trial_id}").json()
    assert trial["params"]["adaptive"]["scaled"] is True and trial["params"]["adaptive"]["gamma"] == setting["gamma"]
    r = op.get(f"/api/trials/{trial_id}/adaptive")
    assert r.status_code == 200, r.text
    live = r.json()
    samples = read_samples(server.database_url, trial_id)
    assert live["n"] == len(samples) > 500 and set(live["channels"]) == set(CHANNELS)
    model, _, _ = resolve_model(Store(server.database_url), str(models["path"]))
    offline = replay(
        samples, model, make_policy("yield", floor=0.2, ramp=0.05), setting["gamma"], scaled=True, task_kind="path"
    )
    for name in CHANNELS:
        got = np.array([np.nan if v is None else v for v in live["channels"][name]], dtype=float)
        np.testing.assert_allclose(got, offline[name].astype(float), rtol=0, atol=1e-9, err_msg=name)
    assert (offline["segment"] >= 0).any()  # the push out of the tube is a contact segment
    # the 4 mm push is decided intentional and the constraint yields: the rows really carry s·f₀
    assert offline["decision"].any() and offline["scale"].min() < 0.5
    # a fixed trial has no channels
    assert op.get(f"/api/trials/{trial_id}/adaptive").status_code == 200
    fixed = op.get("/api/trials", params={"limit": 1000}).json()
    other = next(t["id"] for t in fixed if t["id"] != trial_id and t["source"] != "mouse")
    assert op.get(f"/api/trials/{other}/adaptive").status_code == 404


def test_a_live_modulate_trial_stores_channels_equal_to_its_replay(server, op, models):
    """policy modulate: the servo process scales by max(floor, 1 − p) with the calibrator computed when the
    setting was attached; the stored channels (p included) equal the offline replay with that calibrator."""
    body = {"model_id": models["path"], "sp": 0.9, "policy": "modulate", "policy_params": {"floor": 0.2}}
    trial_id, setting, fig = run_live_trial(
        server, op, body, lambda t: (-0.015, -0.030) if t < 0.5 else (-0.015, -0.024), 2.5
    )
    assert setting["calibrator"] is not None and fig["m"] is not None and abs(fig["m"] - 1) < 1e-2
    live = op.get(f"/api/trials/{trial_id}/adaptive").json()
    samples = read_samples(server.database_url, trial_id)
    assert live["n"] == len(samples) > 1000 and live["settings"]["policy"] == "modulate"
    model, _, _ = resolve_model(Store(server.database_url), str(models["path"]))
    cal = IntentCalibrator.from_dict(setting["calibrator"])
    offline = replay(
        samples,
        model,
        make_policy("modulate", floor=0.2),
        setting["gamma"],
        calibrator=cal,
        scaled=True,
        task_kind="path",
    )
    for name in CHANNELS:
        got = np.array([np.nan if v is None else v for v in live["channels"][name]], dtype=float)
        np.testing.assert_allclose(got, offline[name].astype(float), rtol=0, atol=1e-9, err_msg=name)
    # modulate really scaled the constraint by 1 − p (floored), p being the calibrator's value of the score
    scored = ~np.isnan(offline["score"])
    assert scored.any() and offline["p"][scored].max() > 0.5 and offline["scale"].min() < 0.5
    np.testing.assert_allclose(offline["p"][scored], [cal(s) for s in offline["score"][scored]], rtol=0, atol=0)
    after = offline["scale"][1:][scored[:-1]]  # s of step k + 1 from the p after row k (held between instants)
    np.testing.assert_allclose(after, np.maximum(0.2, 1 - offline["p"][:-1][scored[:-1]]), rtol=0, atol=1e-12)
