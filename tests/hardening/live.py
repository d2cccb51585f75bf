"""A live trial on a real server for the hardening tests: a session started by the operator, the subject's
client in it, a pointer websocket driving the hand, and the servo process's published figures."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import httpx
import websockets

from tests.api.test_runner_fixtures import make_session


def start_live_trial(base: str, op) -> dict:
    """Start a path trial; returns {sess, subject (httpx client), cookie, trial_id}."""
    sess = make_session(op, kinds=("path", "path"))
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    subj = httpx.Client(base_url=base, timeout=30)
    subj.get(sess["link"])
    subj.post(f"/api/s/{sess['token']}/begin")
    r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
    assert r.json()["state"] == "running", r.text
    cookie = "; ".join(f"{k}={v}" for k, v in subj.cookies.items())
    return {"sess": sess, "subject": subj, "cookie": cookie, "trial_id": r.json()["trial_id"]}


def pointer_url(base: str, token: str) -> str:
    return base.replace("http://", "ws://") + f"/ws/s/{token}/pointer"


class PointerDriver:
    """Drive the hand at ~125 Hz over the pointer websocket in a background thread until stop()."""

    def __init__(self, base: str, live: dict):
        self.url, self.cookie = pointer_url(base, live["sess"]["token"]), live["cookie"]
        self._stop = threading.Event()
        self.sent = 0
        self.error: BaseException | None = None
        self._t = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)

    async def _run(self):
        try:
            async with websockets.connect(self.url, additional_headers={"Cookie": self.cookie}) as w:
                t0 = time.monotonic()
                while not self._stop.is_set():
                    x = -0.02 + 0.002 * ((time.monotonic() - t0) % 5)
                    await w.send(json.dumps({"type": "pointer", "samples": [[self.sent, self.sent * 8.0, x, -0.03]]}))
                    self.sent += 1
                    await asyncio.sleep(0.008)
        except BaseException as exc:  # reported to the test
            self.error = exc

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(10)


def trial_health(op, session_id: int) -> dict:
    """The servo process's published figures of the session's running trial (m, q, lag_p99, lag_max, …)."""
    return op.get(f"/api/runner/sessions/{session_id}").json()


def servo_health(base: str, op_cookie: str, session_id: int, timeout: float = 10.0) -> dict:
    """The servo figures the operator's live websocket publishes (first message carrying them)."""
    from websockets.sync.client import connect

    url = base.replace("http://", "ws://") + f"/ws/sessions/{session_id}/live"
    deadline = time.monotonic() + timeout
    with connect(url, additional_headers={"Cookie": op_cookie}) as w:
        while time.monotonic() < deadline:
            m = json.loads(w.recv(timeout=timeout))
            if m.get("health") and m["health"].get("lag_max") is not None:
                return m["health"]
    raise AssertionError("no servo figures published")


def cookie_of(client) -> str:
    return "; ".join(f"{k}={v}" for k, v in client.cookies.items())
