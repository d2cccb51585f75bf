"""Live device demo (make run): the simulated Omni in a real-time servo loop, driven from a web page.

The demo itself (tube or wall, the servo process) is backend/runner/demo.py; these are its routes, which
select the mode (`"tube"` | `"wall"`).  The hand position comes from
POST /api/demo/hand {x, y} (m) or the websocket /api/demo/ws, which also streams the live state
(tip, hand, |f|, penetration, m, q, lag, misses) at ~30 Hz.  Operator only (it drives a servo process):
the page redirects to /login, the API answers 401/403, the websocket is refused (HTTP 403).

Routes: GET /demo (the page), GET /api/demo/geometry, GET /api/demo/state, POST /api/demo/start {mode},
POST /api/demo/stop, POST /api/demo/mode {mode}, POST /api/demo/hand {x, y}, WS /api/demo/ws.
"""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, Depends, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, RedirectResponse
from pydantic import Field, ValidationError

import frontend
from backend import auth
from backend.api.deps import demo_of, get_db, get_db_session, get_demo, require_operator
from backend.db import Database
from backend.runner.demo import HAND_RANGE, LiveDemo, Mode
from backend.schemas import Body, DemoGeometryOut, DemoHandOut, DemoStateOut

FRONTEND = frontend.root()
router = APIRouter(tags=["demo"])
operator = [Depends(require_operator)]
STREAM_PERIOD = 1 / 30  # s


class StartIn(Body):
    mode: Mode | None = None


class ModeIn(Body):
    mode: Mode


class HandIn(Body):
    x: float = Field(ge=-HAND_RANGE, le=HAND_RANGE, allow_inf_nan=False, description="hand x (m)")
    y: float = Field(ge=-HAND_RANGE, le=HAND_RANGE, allow_inf_nan=False, description="hand y (m)")


@router.get("/demo", include_in_schema=False, response_class=FileResponse)
def demo_page(request: Request, s=Depends(get_db_session)):
    if not auth.is_operator(s, request):
        return RedirectResponse("/login?next=/demo", status_code=303)
    return FileResponse(FRONTEND / "demo.html", headers={"Cache-Control": "no-store"})


@router.get(
    "/api/demo/geometry", response_model=DemoGeometryOut, dependencies=operator, response_model_exclude_unset=True
)
def geometry(demo: LiveDemo = Depends(get_demo)) -> dict:
    return demo.geometry()


@router.get("/api/demo/state", response_model=DemoStateOut, dependencies=operator, response_model_exclude_unset=True)
def state(demo: LiveDemo = Depends(get_demo)) -> dict:
    return demo.snapshot()


@router.post("/api/demo/start", response_model=DemoStateOut, dependencies=operator, response_model_exclude_unset=True)
def start(body: StartIn | None = None, demo: LiveDemo = Depends(get_demo)) -> dict:
    demo.start(body.mode if body else None)
    return demo.snapshot()


@router.post("/api/demo/stop", response_model=DemoStateOut, dependencies=operator, response_model_exclude_unset=True)
def stop(demo: LiveDemo = Depends(get_demo)) -> dict:
    demo.stop()
    return demo.snapshot()


@router.post("/api/demo/mode", response_model=DemoStateOut, dependencies=operator, response_model_exclude_unset=True)
def set_mode(body: ModeIn, demo: LiveDemo = Depends(get_demo)) -> dict:
    demo.set_mode(body.mode)
    return demo.snapshot()


@router.post("/api/demo/hand", response_model=DemoHandOut, dependencies=operator, response_model_exclude_unset=True)
def set_hand(body: HandIn, demo: LiveDemo = Depends(get_demo)) -> dict:
    demo.set_hand(body.x, body.y)
    return {"hand_set": list(demo.hand_xy), "running": demo.running}


def _errors(exc: ValidationError) -> dict:
    e = exc.errors()[0]
    return {"error": {"field": ".".join(str(p) for p in e["loc"]) or "message", "reason": e["msg"]}}


async def handle_message(demo: LiveDemo, text: str) -> dict | None:
    """One websocket message: {"x", "y"} sets the hand, {"mode"} the constraint, {"cmd": "start"|"stop"}."""
    try:
        msg = json.loads(text)
    except ValueError:
        return {"error": {"field": "message", "reason": "not JSON"}}
    if not isinstance(msg, dict):
        return {"error": {"field": "message", "reason": "expected a JSON object"}}
    try:
        if "x" in msg or "y" in msg:
            h = HandIn.model_validate(msg)
            demo.set_hand(h.x, h.y)
        if "mode" in msg:
            demo.set_mode(ModeIn.model_validate({"mode": msg["mode"]}).mode)
    except ValidationError as exc:
        return _errors(exc)
    cmd = msg.get("cmd")
    if cmd == "start":
        await asyncio.to_thread(demo.start)
    elif cmd == "stop":
        await asyncio.to_thread(demo.stop)
    elif cmd is not None:
        return {"error": {"field": "cmd", "reason": "must be 'start' or 'stop'"}}
    return None


def _ws_operator(db: Database, ws: WebSocket) -> bool:
    with db.session() as s:
        return auth.is_operator(s, ws)


@router.websocket("/api/demo/ws")
async def demo_ws(ws: WebSocket, demo: LiveDemo = Depends(get_demo), db: Database = Depends(get_db)) -> None:
    if not await asyncio.to_thread(_ws_operator, db, ws):
        await ws.close(code=4403)  # before accept: the handshake is refused (403)
        return
    await ws.accept()

    async def receive() -> None:
        while True:
            reply = await handle_message(demo, await ws.receive_text())
            if reply:
                await ws.send_text(json.dumps(reply))

    receiver = asyncio.create_task(receive())
    try:
        while not receiver.done():
            await ws.send_text(json.dumps({"state": demo.snapshot()}))
            await asyncio.sleep(STREAM_PERIOD)
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        receiver.cancel()
        if receiver.done() and not receiver.cancelled():
            receiver.exception()  # retrieved: a disconnect is the normal end


async def shutdown(app) -> None:
    if getattr(app.state, "demo", None) is not None:
        demo_of(app).stop()
