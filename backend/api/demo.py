"""Live device demo (make run): the simulated Omni in a real-time servo loop, driven from a web page.

A guidance tube (a gentle S-curve, r = 4 mm) and a wall (x > 45 mm forbidden) built directly from
device/geometry + device/constraints; the page selects which one is enforced (`mode` "tube" | "wall": both
at once would pull the tip back to the tube while it pushes on the wall).  The loop runs in its own thread
(device/loop.py RealTimeRunner) so the web server cannot stall it; the hand position comes from
POST /api/demo/hand {x, y} (m) or the websocket /api/demo/ws, which also streams the live state
(tip, hand, |f|, penetration, m, q, lag, misses) at ~30 Hz.  Open (no sign-in): it touches no stored data.

Routes: GET /demo (the page), GET /api/demo/geometry, GET /api/demo/state, POST /api/demo/start {mode},
POST /api/demo/stop, POST /api/demo/mode {mode}, POST /api/demo/hand {x, y}, WS /api/demo/ws.
"""
from __future__ import annotations

import asyncio
import json
import math
import threading
import time
from pathlib import Path
from typing import Literal

import numpy as np
from fastapi import APIRouter, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field, ValidationError

from device.constraints import GuidanceConstraint, RegionalConstraint
from device.geometry import Polyline, Wall
from device.loop import LoopState, RealTimeRunner, ServoLoop
from device.omni import SimulatedOmni
from device.recorder import Recorder
from device.workspace import DEFAULT_WORKSPACE, Workspace

FRONTEND = Path(__file__).resolve().parent.parent.parent / "frontend"
router = APIRouter(tags=["demo"])

TUBE_RADIUS = 0.004          # m
TUBE_K, TUBE_D = 800.0, 0.5  # N/m, N·s/m
WALL_X = 0.045               # m, forbidden region x > WALL_X
WALL_K, WALL_D = 800.0, 0.5
STREAM_PERIOD = 1 / 30       # s
FIGURES_PERIOD = 0.2         # s between refreshes of the real-time-block figures
HAND_RANGE = 0.25            # m, accepted |x|, |y| (clamped to the workspace by the loop)
Mode = Literal["tube", "wall"]


def demo_path() -> np.ndarray:
    """Dense S-curve from (−80, −35) mm to (20, −35) mm, 0.2 mm spacing."""
    x = np.linspace(-0.080, 0.020, 501)
    y = -0.035 + 0.012 * np.sin(2 * np.pi * (x + 0.080) / 0.100)
    return np.column_stack([x, y])


class DemoConstraint:
    """The demo's tube or wall, whichever `mode` selects (the loop calls force() per sample)."""

    def __init__(self) -> None:
        self.path = Polyline(demo_path())
        self.wall = Wall(WALL_X, 0.0, 1.0, 0.0)
        self.tube = GuidanceConstraint(self.path, TUBE_RADIUS, TUBE_K, TUBE_D)
        self.regional = RegionalConstraint([self.wall], WALL_K, WALL_D)
        self.regional.active = 0
        self.mode: str = "tube"
        self._active = self.tube

    def set_mode(self, mode: str) -> None:
        self._active = self.tube if mode == "tube" else self.regional
        self.mode = mode

    def force(self, x, y, vx, vy):
        return self._active.force(x, y, vx, vy)


class DemoHand:
    """HandInput whose position the web handlers set (one tuple assignment: never torn)."""

    def __init__(self, x: float, y: float):
        self.xy = (x, y)
        self.updated = time.monotonic()

    def set(self, x: float, y: float) -> None:
        self.xy = (float(x), float(y))
        self.updated = time.monotonic()

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        x, y = self.xy
        return x, y, 0


def _num(v):
    """JSON-safe float (NaN/inf → None)."""
    v = float(v)
    return v if math.isfinite(v) else None


class LiveDemo:
    """One demo device loop per server, started on demand."""

    def __init__(self, workspace: Workspace = DEFAULT_WORKSPACE):
        self.workspace = workspace
        self.constraint = DemoConstraint()
        start = self.constraint.path.points[0]
        self.hand = DemoHand(float(start[0]), float(start[1]))
        self.runner: RealTimeRunner | None = None
        self.loop: ServoLoop | None = None
        self._guard = threading.Lock()
        self._figures: dict = {}
        self._figures_at = 0.0

    @property
    def running(self) -> bool:
        return self.runner is not None and self.runner.running

    def start(self, mode: str | None = None) -> None:
        with self._guard:
            if mode:
                self.constraint.set_mode(mode)
            if self.running:
                return
            device = SimulatedOmni()
            hx, hy = self.hand.xy
            w = self.workspace
            hx, hy = min(max(hx, w.x_min), w.x_max), min(max(hy, w.y_min), w.y_max)
            device.place_tip(hx, hy, w.z_plane)
            self.loop = ServoLoop(device, self.constraint, Recorder(keep=False, chunk_samples=1000),
                                  self.hand, w)
            self.runner = RealTimeRunner(self.loop)
            self._figures, self._figures_at = {}, 0.0
            self.runner.start()

    def stop(self) -> None:
        with self._guard:
            if self.runner is not None:
                self.runner.stop()
                self._figures = self.runner.figures()

    def figures(self) -> dict:
        now = time.monotonic()
        if self.runner is not None and self.running and now - self._figures_at >= FIGURES_PERIOD:
            self._figures, self._figures_at = self.runner.figures(), now
        return self._figures

    def snapshot(self) -> dict:
        out = {"running": self.running, "mode": self.constraint.mode, "hand_set": list(self.hand.xy)}
        if self.loop is None:
            return out
        st = self.loop.state
        fig = self.figures()
        out.update(
            t=_num(st.t), x=_num(st.x), y=_num(st.y), z=_num(st.z), hx=_num(st.hx), hy=_num(st.hy),
            fx=_num(st.fx), fy=_num(st.fy), f=_num(st.f), penetration=_num(st.penetration),
            xeq=[_num(st.xeq_x), _num(st.xeq_y)], fb=_num(math.hypot(st.fbx, st.fby, st.fbz)),
            saturated=int(st.saturated), lag=_num(st.lag), steps=int(st.steps),
            m=fig.get("m"), q=fig.get("q"), dt_real=fig.get("dt_real"), lag_p99=fig.get("lag_p99"),
            lag_max=fig.get("lag_max"), misses=fig.get("misses"), samples=fig.get("samples"),
            error=fig.get("error"),
        )
        return out

    def geometry(self) -> dict:
        pts = self.constraint.path.points
        w = self.constraint.wall
        return {"path": pts[::5].tolist() + [pts[-1].tolist()], "tube_radius": TUBE_RADIUS,
                "wall": {"px": w.px, "py": w.py, "nx": w.nx, "ny": w.ny},
                "K": {"tube": TUBE_K, "wall": WALL_K}, "workspace": self.workspace.to_dict(),
                "modes": ["tube", "wall"]}


class StartIn(BaseModel):
    mode: Mode | None = None


class ModeIn(BaseModel):
    mode: Mode


class HandIn(BaseModel):
    x: float = Field(ge=-HAND_RANGE, le=HAND_RANGE, allow_inf_nan=False, description="hand x (m)")
    y: float = Field(ge=-HAND_RANGE, le=HAND_RANGE, allow_inf_nan=False, description="hand y (m)")


def get_demo(app) -> LiveDemo:
    demo = getattr(app.state, "demo", None)
    if demo is None:
        demo = app.state.demo = LiveDemo()
    return demo


@router.get("/demo", include_in_schema=False)
def demo_page() -> FileResponse:
    return FileResponse(FRONTEND / "demo.html", headers={"Cache-Control": "no-store"})


@router.get("/api/demo/geometry")
def geometry(request: Request) -> dict:
    return get_demo(request.app).geometry()


@router.get("/api/demo/state")
def state(request: Request) -> dict:
    return get_demo(request.app).snapshot()


@router.post("/api/demo/start")
def start(request: Request, body: StartIn | None = None) -> dict:
    demo = get_demo(request.app)
    demo.start(body.mode if body else None)
    return demo.snapshot()


@router.post("/api/demo/stop")
def stop(request: Request) -> dict:
    demo = get_demo(request.app)
    demo.stop()
    return demo.snapshot()


@router.post("/api/demo/mode")
def set_mode(request: Request, body: ModeIn) -> dict:
    demo = get_demo(request.app)
    demo.constraint.set_mode(body.mode)
    return demo.snapshot()


@router.post("/api/demo/hand")
def set_hand(request: Request, body: HandIn) -> dict:
    demo = get_demo(request.app)
    demo.hand.set(body.x, body.y)
    return {"hand_set": list(demo.hand.xy), "running": demo.running}


def _errors(exc: ValidationError) -> dict:
    e = exc.errors()[0]
    return {"error": {"field": ".".join(str(p) for p in e["loc"]) or "message", "reason": e["msg"]}}


def handle_message(demo: LiveDemo, text: str) -> dict | None:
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
            demo.hand.set(h.x, h.y)
        if "mode" in msg:
            demo.constraint.set_mode(ModeIn.model_validate({"mode": msg["mode"]}).mode)
    except ValidationError as exc:
        return _errors(exc)
    cmd = msg.get("cmd")
    if cmd == "start":
        demo.start()
    elif cmd == "stop":
        demo.stop()
    elif cmd is not None:
        return {"error": {"field": "cmd", "reason": "must be 'start' or 'stop'"}}
    return None


@router.websocket("/api/demo/ws")
async def demo_ws(ws: WebSocket) -> None:
    await ws.accept()
    demo = get_demo(ws.app)

    async def receive() -> None:
        while True:
            reply = handle_message(demo, await ws.receive_text())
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
    demo = getattr(app.state, "demo", None)
    if demo is not None:
        demo.stop()
