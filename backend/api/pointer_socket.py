"""The subject page's pointer websocket, WS /ws/s/{token}/pointer: pointer samples in, the latest state out.

State out is **latest-only, per socket** (`StateStream`): every 1/STATE_HZ the newest snapshot is sent as
frame k, but only while fewer than STATE_WINDOW frames are unacknowledged; the page acknowledges each frame
it has handled (`{"type": "ack", "k": k}`).  A page that falls behind (a slow laptop, a busy main thread)
therefore never has more than STATE_WINDOW stale frames queued: the ticks it misses are dropped here, not
queued in TCP and the browser, and the next frame it gets is the newest state.  (Without it a starved page
fell ~8 s behind and its socket dropped.)  Dropped ticks are counted (`stream` in the session messages and
the trial's quality record).

How the socket ended decides what happens to a running trial (LiveSession.pointer_lost): a clean close
(close code 1000/1001, or the page's `{"type": "bye"}` on pagehide) means the page was closed or reloaded
and ends it at once; an abrupt loss (no close frame: 1006, a network drop) gives the page
ACLAB_RECONNECT_GRACE_S to come back before the trial ends, the hand held meanwhile (input_health).
"""

from __future__ import annotations

import asyncio
import json
import math
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.runner import _ws_live
from backend.runner import session_views
from backend.security.ws_guard import FLOOD_PAUSE_S, FrameGuard

router = APIRouter(tags=["runner"])
STATE_HZ = 100.0
STATE_WINDOW = 2  # state frames in flight (sent, not yet acknowledged) before further ticks are dropped
SESSION_EVERY = 10  # every 10th frame sent also carries the session's public state (and on every change)
CLEAN_CLOSE = (1000, 1001)  # the page closed the socket itself (navigation, reload, close)


class StateStream:
    """Latest-only flow control of one socket's state frames (numbered from 1)."""

    def __init__(self, window: int = STATE_WINDOW, on_drop=None):
        self.window, self.on_drop = window, on_drop
        self.sent = 0  # frames sent
        self.acked = 0  # highest frame the page acknowledged
        self.dropped = 0  # ticks skipped because the page had not taken the previous frames

    def may_send(self) -> bool:
        if self.sent - self.acked < self.window:
            return True
        self.dropped += 1
        if self.on_drop is not None:
            self.on_drop()
        return False

    def ack(self, k) -> None:
        if isinstance(k, int) and not isinstance(k, bool) and self.acked < k <= self.sent:
            self.acked = k

    def counts(self) -> dict:
        return {"sent": self.sent, "acked": self.acked, "dropped": self.dropped}


async def _send_states(ws: WebSocket, live, owner, guard: FrameGuard, stream: StateStream) -> None:
    period, last_state = 1.0 / STATE_HZ, None
    while True:
        if stream.may_send():
            snap = session_views.snapshot(live) or {}
            stream.sent += 1
            msg = {"type": "tip", "k": stream.sent, "st": time.time(), **snap, "owner": live.pointer_owner is owner}
            if stream.sent % SESSION_EVERY == 1 or live.state != last_state:
                last_state = live.state
                msg["session"] = session_views.public_state(live)
                msg["frames"] = guard.counts
                msg["stream"] = stream.counts()
            await ws.send_text(json.dumps(msg))
        await asyncio.sleep(period)


@router.websocket("/ws/s/{token}/pointer")
async def pointer_ws(ws: WebSocket, token: str):
    """Only the session's subject drives the hand; the newest connection of that subject owns the input."""
    live = await _ws_live(ws, token, "pointer")
    if live is None:
        return
    await ws.accept()
    owner = object()
    epoch = await asyncio.to_thread(live.pointer_connected, owner)  # its samples start a new sequence
    guard = FrameGuard(counts=live.hand.frames)  # the session's counts: each trial's record keeps its share
    stream = StateStream(on_drop=lambda: live.stale_frame(owner))
    await ws.send_text(json.dumps({"type": "hello", "epoch": epoch, "window": stream.window}))
    sender = asyncio.create_task(_send_states(ws, live, owner, guard, stream))
    code, bye = 1006, False
    try:
        while True:
            raw = await ws.receive()
            if raw["type"] == "websocket.disconnect":
                code = int(raw.get("code") or 1006)
                break
            live.touch()
            m, throttled = guard.take(raw)  # size, rate and shape checks (backend/security/ws_guard.py)
            if m is None:
                if throttled:
                    await asyncio.sleep(FLOOD_PAUSE_S)
                continue
            kind = m.get("type")
            if kind == "ack":
                stream.ack(m.get("k"))
            elif kind == "pointer" and live.pointer_owner is owner and isinstance(m.get("samples"), list):
                try:
                    live.hand.push(m["samples"], epoch)
                except (OverflowError, TypeError, ValueError):  # e.g. a seq of 1e400: the batch is dropped
                    guard.counts["malformed"] += 1
            elif kind == "bye":
                bye = True
            elif kind == "ping":
                t0 = m.get("t")
                t = t0 if isinstance(t0, (int, float)) and math.isfinite(t0) else None
                pong = {
                    "type": "pong",
                    "t": t,
                    "server_t": time.time(),
                    "frames": guard.counts,
                    "stream": stream.counts(),
                }
                await ws.send_text(json.dumps(pong))
    except (WebSocketDisconnect, RuntimeError, ValueError) as exc:
        code = int(getattr(exc, "code", 1006) or 1006)
    finally:
        sender.cancel()
        await asyncio.to_thread(live.pointer_lost, owner, closed=bye or code in CLEAN_CLOSE)
