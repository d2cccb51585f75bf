"""Runner endpoints against a real server: role scoping, the pointer websocket, bad input, operator flow."""

from __future__ import annotations

import asyncio
import json
import time
from contextlib import contextmanager

import httpx
import pytest
import websockets

from tests.api.test_runner_fixtures import make_session


@contextmanager
def subject_client(base, sess):
    with httpx.Client(base_url=base, timeout=30) as c:
        assert c.get(sess["link"]).status_code == 200  # the page grants this browser the subject cookie
        yield c


def cookie_header(client: httpx.Client) -> str:
    return "; ".join(f"{k}={v}" for k, v in client.cookies.items())


def ws_url(base, path):
    return base.replace("http://", "ws://") + path


async def ws_refused(url, cookie) -> bool:
    try:
        async with websockets.connect(url, additional_headers={"Cookie": cookie} if cookie else None) as w:
            await asyncio.wait_for(w.recv(), 2)
    except (websockets.InvalidStatus, websockets.ConnectionClosed):
        return True
    return False


def test_subject_link_cannot_reach_operator_endpoints_or_another_session(server, op):
    base = server.base_url
    a, b = make_session(op, kinds=("path",)), make_session(op, kinds=("path",))
    with subject_client(base, a) as subj:
        for method, path in [
            ("GET", "/api/runner/sessions"),
            ("POST", f"/api/sessions/{a['id']}/start"),
            ("POST", f"/api/sessions/{a['id']}/abort"),
            ("GET", f"/api/runner/sessions/{a['id']}"),
        ]:
            assert subj.request(method, path).status_code == 403, path
        r = subj.get("/ui/console", follow_redirects=False)
        assert r.status_code in (303, 307) and "/login" in r.headers["location"]
        assert subj.get(f"/api/s/{a['token']}/state").status_code == 200
        # the token is the capability (backend/auth.py): subject endpoints take no session id, a made-up
        # token is unknown, and this browser's cookie never drives another session's hand or reads its live data
        assert subj.get("/api/s/not-a-token/state").status_code == 404
        assert subj.get(f"/api/s/{a['token']}/state").json()["session_id"] == a["id"]
        cookie = cookie_header(subj)
        assert asyncio.run(ws_refused(ws_url(base, f"/ws/s/{b['token']}/pointer"), cookie))
        assert asyncio.run(ws_refused(ws_url(base, f"/ws/sessions/{a['id']}/live"), cookie))
        assert asyncio.run(ws_refused(ws_url(base, f"/s/{b['token']}/view"), cookie))
    # no cookie at all: pointer input is refused even with the right link
    assert asyncio.run(ws_refused(ws_url(base, f"/ws/s/{a['token']}/pointer"), None))


def test_bad_input_is_422_with_the_field_and_wrong_state_is_409(server, op):
    sess = make_session(op, kinds=("path",))
    r = op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": -5})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "rest_s"]
    assert op.post("/api/sessions/999999/start", json={}).status_code == 404
    with subject_client(server.base_url, sess) as subj:
        r = subj.post(f"/api/s/{sess['token']}/begin")
        assert r.status_code == 409 and "waiting" in r.json()["detail"]
        assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 2}).status_code == 200
        assert op.post(f"/api/sessions/{sess['id']}/start", json={}).status_code == 409
        assert subj.post(f"/api/s/{sess['token']}/begin").status_code == 200
        r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 2})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "end"]
        r = subj.get(f"/api/s/{sess['token']}/state", params={"aspect": 0})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "aspect"]
        assert op.post(f"/api/sessions/{sess['id']}/abort").status_code == 200
        assert op.get(f"/api/sessions/{sess['id']}").json()["status"] == "aborted"


async def _drive(base, sess, subject_cookie, operator_cookie, target):
    """The subject holds the pointer at `target` while the operator's live socket listens."""

    async def subject():
        url = ws_url(base, f"/ws/s/{sess['token']}/pointer")
        async with websockets.connect(url, additional_headers={"Cookie": subject_cookie}) as w:
            for seq in range(20):
                await w.send(json.dumps({"type": "pointer", "samples": [[seq, 1000.0 + seq, *target]]}))
                await asyncio.sleep(0.01)
            seen, t_end = [], time.monotonic() + 1.5
            while time.monotonic() < t_end:
                m = json.loads(await w.recv())
                if m["type"] == "tip":
                    seen.append(m)
                    await w.send(json.dumps({"type": "ack", "k": m["k"]}))  # latest-only: the next frame
            return seen

    async def operator():
        await asyncio.sleep(0.3)
        url = ws_url(base, f"/ws/sessions/{sess['id']}/live")
        async with websockets.connect(url, additional_headers={"Cookie": operator_cookie}) as w:
            return [json.loads(await w.recv()) for _ in range(15)]

    return await asyncio.gather(subject(), operator())


def test_pointer_samples_drive_the_hand_and_the_operator_live_stream_shows_force_and_health(server, op):
    base = server.base_url
    sess = make_session(op, kinds=("path",))
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    with subject_client(base, sess) as subj:
        subj.post(f"/api/s/{sess['token']}/begin")
        assert subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0}).json()["state"] == "running"
        target = (-0.015, -0.024)  # 6 mm above the path: 4 mm beyond the 2 mm tube
        seen, live = asyncio.run(_drive(base, sess, cookie_header(subj), cookie_header(op), target))
    last = seen[-1]
    assert last["hx"] == pytest.approx(target[0]) and last["hy"] == pytest.approx(target[1])
    assert last["ack_seq"] == 19 and last["ack_client_t"] == pytest.approx(1019.0) and last["owner"] is True
    assert last["f"] > 0.2 and last["pen"] > 5e-4 and last["y"] < target[1]  # held back toward the path
    rows = [r for m in live for r in m["samples"]]
    f = live[0]["columns"]["samples"].index("f")
    assert rows and max(r[f] for r in rows) > 0.2  # |f| column of the chart
    health = [m["health"] for m in live if "health" in m and m["health"].get("m")]
    assert health and abs(health[-1]["m"] - 1) < 0.05 and health[-1]["samples"] > 100
    # the subject's socket closed: the unfinished trial was interrupted and will be re-run
    deadline = time.monotonic() + 10  # the server notices the closed socket asynchronously
    while (st := op.get(f"/api/runner/sessions/{sess['id']}").json())[
        "state"
    ] == "running" and time.monotonic() < deadline:
        time.sleep(0.1)
    assert st["state"] == "instructions" and st["interrupted"] == 1 and st["last_trial"]["status"] == "interrupted"
    assert op.get(f"/api/trials/{st['last_trial']['id']}").json()["status"] == "interrupted"


def test_eight_opened_links_of_unstarted_sessions_hold_nothing_and_a_new_session_starts(server, op):
    """Issue 24: opening ACLAB_MAX_LIVE_SESSIONS (8) subject links without starting them made 8 live sessions
    (a viser view each) and refused every new session for 10 min.  Now an opened link holds nothing."""
    from tests.api.test_runner_integrity import _threads_and_listening_ports

    _, ports0 = _threads_and_listening_ports(server.pid)
    links = [make_session(op, kinds=("path",)) for _ in range(8)]

    async def pointer(token: str, cookie: str) -> str:
        url = ws_url(server.base_url, f"/ws/s/{token}/pointer")
        async with websockets.connect(url, additional_headers={"Cookie": cookie}) as w:
            return json.loads(await asyncio.wait_for(w.recv(), 20))["type"]

    for s in links:
        with subject_client(server.base_url, s) as subj:
            assert subj.get(f"/api/s/{s['token']}/state").json()["state"] == "waiting"
            assert asyncio.run(pointer(s["token"], cookie_header(subj))) == "hello"  # the page's socket works
    _, ports1 = _threads_and_listening_ports(server.pid)
    assert ports1 <= ports0  # no viser server (a listening port) for any of the 8
    new = make_session(op, kinds=("path",))
    r = op.post(f"/api/sessions/{new['id']}/start", json={"rest_s": 1})
    assert r.status_code == 200 and r.json()["state"] == "instructions"
    assert op.post(f"/api/sessions/{new['id']}/abort").status_code == 200
