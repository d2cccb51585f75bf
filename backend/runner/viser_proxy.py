"""Serve viser's client through FastAPI so the subject needs one URL on one port.

viser 1.1.1 ships its client as one self-contained index.html (no CDN) and connects its websocket to the
page's own URL (`location.href` → ws://…, query and trailing slash dropped).  So the subject page embeds
`/s/{token}/view/` in an iframe: FastAPI returns viser's index.html there, and the websocket the client opens
at `/s/{token}/view` is relayed byte for byte to the session's ViserServer on 127.0.0.1:<ephemeral port>,
keeping viser's "viser-v…" subprotocol.  The session token in the path gates both.
"""

from __future__ import annotations

import asyncio
from importlib.util import find_spec
from pathlib import Path

import websockets
from fastapi import WebSocket, WebSocketDisconnect
from websockets.typing import Subprotocol

# found, not imported: viser (its own web server) loads only when a session shows a view (task_view.py)
_VISER = find_spec("viser")
assert _VISER is not None and _VISER.origin is not None  # a dependency (pyproject.toml), installed as a package
VISER_INDEX = Path(_VISER.origin).resolve().parent / "client" / "build" / "index.html"


async def relay(ws: WebSocket, port: int) -> None:
    """Accept `ws` and pump messages both ways between it and ws://127.0.0.1:port until either side closes."""
    offered = [p.strip() for p in ws.headers.get("sec-websocket-protocol", "").split(",") if p.strip()]
    sub = next((p for p in offered if p.startswith("viser-v")), None)
    async with websockets.connect(
        f"ws://127.0.0.1:{port}",
        subprotocols=[Subprotocol(sub)] if sub else None,
        max_size=None,
        compression=None,
        open_timeout=5,
    ) as upstream:
        await ws.accept(subprotocol=sub)

        async def down() -> None:
            async for msg in upstream:
                if isinstance(msg, bytes):
                    await ws.send_bytes(msg)
                else:
                    await ws.send_text(msg)

        async def up() -> None:
            while True:
                m = await ws.receive()
                if m["type"] == "websocket.disconnect":
                    return
                if m.get("bytes") is not None:
                    await upstream.send(m["bytes"])
                elif m.get("text") is not None:
                    await upstream.send(m["text"])

        tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        except (WebSocketDisconnect, websockets.ConnectionClosed):
            pass
        finally:
            for t in tasks:
                t.cancel()
            try:
                await ws.close()
            except RuntimeError:
                pass
