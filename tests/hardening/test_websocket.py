"""Issue 14, the pointer websocket: a 13.4 MB frame blocked all HTTP for 1.28 s, a flood of 23 903
messages/s pushed /api/health p99 to 1.5 s, one malformed frame closed the socket and interrupted the trial."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import httpx
import numpy as np
import pytest
import websockets

from backend.security.ws_guard import MAX_FRAME_BYTES, FrameGuard
from tests.hardening.live import pointer_url, start_live_trial

pytestmark = pytest.mark.slow


def test_frame_guard_counts_each_reason():
    g = FrameGuard(max_bytes=100, rate=1000, burst=3)
    assert g.take({"text": '{"type": "ping"}'})[0] == {"type": "ping"}
    assert g.take({"bytes": b"\x00"}) == (None, False)
    assert g.take({"text": "x" * 101}) == (None, False)
    assert g.take({"text": "{"}) == (None, False)
    assert g.take({"text": '{"samples": 3}'}) == (None, False)
    pauses = [g.take({"text": "{}"})[1] for _ in range(30)]
    assert g.counts["rate_limited"] >= 20 and g.counts["too_large"] == 1 and g.counts["malformed"] == 3
    assert 1 <= sum(pauses) <= 4  # the reader yields once per FLOOD_EVERY dropped frames
    assert g.take({"text": "[" * 60_000})[0] is None and g.counts["too_deep"] == 0  # rate-limited first
    g2 = FrameGuard(max_bytes=MAX_FRAME_BYTES)
    assert g2.take({"text": '{"samples": ' + "[" * 30_000 + "]" * 30_000 + "}"}) == (None, False)
    assert g2.counts["too_deep"] == 1  # RecursionError: dropped and counted, not raised


def test_a_deeply_nested_frame_leaves_the_socket_and_the_trial_alive_and_the_trial_keeps_the_counts(op, server):
    """Issue 24: one frame of 60,000 "[" raised RecursionError in the parser, which closed the socket and
    interrupted the trial; now it is dropped (too_deep), and the trial's quality record keeps the counts."""
    live = start_live_trial(server.base_url, op)
    url = pointer_url(server.base_url, live["sess"]["token"])

    def status_then_abort() -> str:  # while the socket is open (closing it is the page leaving: issue 13)
        status = op.get(f"/api/trials/{live['trial_id']}").json()["status"]
        assert op.post(f"/api/sessions/{live['sess']['id']}/abort").status_code == 200
        return status

    async def nested_then_ping():
        async with websockets.connect(url, additional_headers={"Cookie": live["cookie"]}) as w:
            await w.send("[" * 60_000)
            await w.send('{"samples": ' + "[" * 30_000 + "]" * 30_000 + "}")
            await w.send(json.dumps({"type": "ping", "t": 24}))
            while True:
                m = json.loads(await asyncio.wait_for(w.recv(), 30))
                if m.get("type") == "pong":
                    return m["t"], await asyncio.to_thread(status_then_abort)

    assert asyncio.run(nested_then_ping()) == (24, "running")  # the socket lived on, and so did the trial
    trial = op.get(f"/api/trials/{live['trial_id']}").json()
    frames = trial["quality"]["frames"]
    assert frames["too_deep"] == 2 and frames["accepted"] >= 1, frames


class HealthProbe:
    """Sequential GET /api/health from a thread; latencies in s."""

    def __init__(self, base):
        self.base, self.lat, self._stop = base, [], threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        with httpx.Client(base_url=self.base, timeout=30) as c:
            while not self._stop.is_set():
                t0 = time.perf_counter()
                assert c.get("/api/health").status_code == 200
                self.lat.append(time.perf_counter() - t0)
                time.sleep(0.01)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(30)


MAX_FLOOD = 50_000


async def _flood(url, cookie, seconds, while_open=None):
    """Flood one pointer socket with small frames, some malformed and oversized, then check it lives.
    `while_open()` is called once the socket answered, before it closes (closing the subject's only pointer
    socket is the page going away, which interrupts the trial by design: issue 13)."""
    sent = 0
    async with websockets.connect(url, additional_headers={"Cookie": cookie}, max_size=None) as w:
        for bad in [
            "{",
            "[]",
            '{"type": "pointer", "samples": "x"}',
            b"\x00\x01",
            "x" * 200_000,
            '{"type": "pointer", "samples": [["a", null, 1, 2], [1e400, 0, 0]]}',
        ]:
            await w.send(bad)
        t_end = time.monotonic() + seconds
        frame = json.dumps({"type": "pointer", "samples": [[10**9, 0.0, -0.02, -0.03]]})
        # at most MAX_FLOOD frames (≥ 10 000/s, ten times the rate limit): the backlog left in the socket
        # buffers must drain inside the server's keepalive timeout (uvicorn's 20 s) on a slow machine too —
        # an unbounded 5 s flood left up to ≈ 10 MB queued ahead of the client's pong and the server closed
        while time.monotonic() < t_end and sent < MAX_FLOOD:
            for _ in range(200):
                await w.send(frame)
            sent += 200
            await asyncio.sleep(0)
        # the frames still in the socket buffers drain first, and a ping arriving while the bucket is
        # empty is dropped like any other frame: ping every 0.5 s until one is answered
        frames, pong = None, False
        deadline = time.monotonic() + 60

        async def pinger():
            while True:
                await w.send(json.dumps({"type": "ping", "t": 7}))
                await asyncio.sleep(0.5)

        task = asyncio.create_task(pinger())
        try:
            while time.monotonic() < deadline and not (pong and frames):
                m = json.loads(await asyncio.wait_for(w.recv(), 60))
                pong = pong or (m.get("type") == "pong" and m["t"] == 7)
                frames = m.get("frames") or frames
        finally:
            task.cancel()
        seen = await asyncio.to_thread(while_open) if while_open is not None else None
    return sent, pong, frames, seen


def test_flood_malformed_and_oversized_frames_leave_socket_trial_and_http_alive(op, server):
    live = start_live_trial(server.base_url, op)
    url = pointer_url(server.base_url, live["sess"]["token"])
    with HealthProbe(server.base_url) as probe:
        time.sleep(1.0)
        base_p99 = float(np.percentile(probe.lat, 99)) if probe.lat else 0.0
        n0 = len(probe.lat)
        t0 = time.monotonic()

        def states():
            st = live["subject"].get(f"/api/s/{live['sess']['token']}/state").json()["state"]
            return st, op.get(f"/api/trials/{live['trial_id']}").json()["status"]

        sent, pong, frames, seen = asyncio.run(_flood(url, live["cookie"], 5.0, states))
        drained_s = time.monotonic() - t0 - 6.0
        during = probe.lat[n0:]
    p99 = float(np.percentile(during, 99))
    print(
        f"flood: {sent} frames in ≤ 5 s; counts {frames}; /api/health p99 {1e3 * p99:.1f} ms "
        f"during (before {1e3 * base_p99:.1f} ms, {len(during)} probes); pong {drained_s:.1f} s after the flood"
    )
    assert pong, "the socket must live on"
    assert frames["malformed"] >= 4 and frames["too_large"] >= 1 and frames["rate_limited"] > 0
    assert frames["accepted"] < sent  # most of the flood was dropped unparsed
    assert p99 < 0.5, f"/api/health p99 {p99:.3f} s during the flood"
    assert seen == ("running", "running")  # the session and its trial live on through the flood


def test_a_13_mb_frame_is_refused_without_blocking_http(op, server):
    live = start_live_trial(server.base_url, op)
    token, cookie = live["sess"]["token"], live["cookie"]
    with HealthProbe(server.base_url) as probe:
        time.sleep(0.5)
        n0 = len(probe.lat)

        async def big():
            async with websockets.connect(
                pointer_url(server.base_url, token), additional_headers={"Cookie": cookie}, max_size=None
            ) as w:
                await w.send("[" + "1," * (13_400_000 // 2) + "1]")
                try:  # messages sent before the close (the page's "hello") are read until it comes
                    async with asyncio.timeout(30):
                        while True:
                            await w.recv()
                except websockets.ConnectionClosed:
                    pass
                return w.close_code

        code = asyncio.run(big())
        time.sleep(0.5)
        during = probe.lat[n0:]
    assert code == 1009  # message too big: closed before it is buffered
    assert max(during) < 0.5, f"/api/health max {max(during):.3f} s while the 13 MB frame arrived"
