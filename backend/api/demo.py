"""Live device demo (make run): the simulated Omni in a real-time servo loop, driven from a web page.

A guidance tube (a gentle S-curve, r = 4 mm) and a wall (x > 45 mm forbidden) built directly from
device/geometry + device/constraints; the page selects which one is enforced (`mode` "tube" | "wall": both
at once would pull the tip back to the tube while it pushes on the wall).  The loop runs in its own
process (spawned on start; device/loop.py RealTimeRunner inside it) so the web server can never stall it,
not even through the GIL; shared memory carries the hand in and the state out.  The hand position comes from
POST /api/demo/hand {x, y} (m) or the websocket /api/demo/ws, which also streams the live state
(tip, hand, |f|, penetration, m, q, lag, misses) at ~30 Hz.  Open (no sign-in): it touches no stored data.

Routes: GET /demo (the page), GET /api/demo/geometry, GET /api/demo/state, POST /api/demo/start {mode},
POST /api/demo/stop, POST /api/demo/mode {mode}, POST /api/demo/hand {x, y}, WS /api/demo/ws.
"""
from __future__ import annotations

import asyncio
import gc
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
        for c in (self.tube, self.regional):   # first calls load numba kernels: do it now, not mid-run
            c.force(0.0, -0.035, 0.0, 0.0)

    def set_mode(self, mode: str) -> None:
        self._active = self.tube if mode == "tube" else self.regional
        self.mode = mode

    def force(self, x, y, vx, vy):
        return self._active.force(x, y, vx, vy)


MODES = ("tube", "wall")
# shared-memory layout (float64): inputs written by the server, outputs by the servo process (seqlock)
IN_FIELDS = ("hand_x", "hand_y", "mode", "stop")
OUT_FIELDS = ("t", "x", "y", "z", "hx", "hy", "fx", "fy", "f", "penetration", "xeq_x", "xeq_y", "fbx",
              "fby", "fbz", "saturated", "lag", "steps", "samples", "misses", "m", "q", "dt_real", "lag_p99",
              "lag_max", "lag_max_t", "rt_scheduled", "failed")
IN = {n: i for i, n in enumerate(IN_FIELDS)}
SEQ = len(IN_FIELDS)             # seqlock counter (odd while the servo process writes)
READY = SEQ + 1                  # 1 once the servo thread runs
OUT0 = SEQ + 2
OUT = {n: OUT0 + i for i, n in enumerate(OUT_FIELDS)}
SHARED_LEN = OUT0 + len(OUT_FIELDS)
PUBLISH_EVERY = 5                # samples between state publications by the servo process (5 ms)
FIGURES_EVERY = 200              # samples between real-time-figure publications (0.2 s)


class SharedHand:
    """HandInput reading the hand position the server writes into shared memory (intent 0: mouse)."""

    def __init__(self, shared):
        self.shared = shared

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        sh = self.shared
        return sh[0], sh[1], 0


def _publish(shared, st: LoopState, fig: dict | None) -> None:
    shared[SEQ] += 1
    vals = (st.t, st.x, st.y, st.z, st.hx, st.hy, st.fx, st.fy, st.f, st.penetration, st.xeq_x, st.xeq_y,
            st.fbx, st.fby, st.fbz, st.saturated, st.lag, st.steps)
    shared[OUT0:OUT0 + len(vals)] = vals
    if fig is not None:
        for k in ("samples", "misses", "m", "q", "dt_real", "lag_p99", "lag_max", "lag_max_t", "rt_scheduled"):
            v = fig.get(k)
            shared[OUT[k]] = math.nan if v is None else float(v)
        shared[OUT["failed"]] = 1.0 if fig.get("error") else 0.0
    shared[SEQ] += 1


class PublishingRunner(RealTimeRunner):
    """RealTimeRunner that, from the servo thread itself, publishes the state every 5 samples (figures every
    200) and picks up mode changes and the stop flag: no second Python thread competes for the GIL."""

    def __init__(self, loop: ServoLoop, shared, constraint: DemoConstraint):
        import os

        super().__init__(loop)
        self.shared, self.constraint = shared, constraint
        self._parent = os.getppid()

    def _account(self, t_sim: float, t_cpu: float, lag: float) -> None:
        super()._account(t_sim, t_cpu, lag)
        n = self.n
        if n % PUBLISH_EVERY:
            return
        sh = self.shared
        mode = MODES[int(sh[IN["mode"]])]
        if mode != self.constraint.mode:
            self.constraint.set_mode(mode)
        _publish(sh, self.loop.state, self.figures_unlocked() if n % FIGURES_EVERY == 0 else None)
        if sh[IN["stop"]] != 0.0 or (n % 1000 == 0 and _orphaned(self._parent)):
            self._stop.set()            # asked to stop, or the server died (even by SIGKILL)


def _orphaned(parent_pid: int) -> bool:
    import os

    return os.getppid() != parent_pid


def _servo_process(shared, workspace: dict) -> None:
    """Servo process main: the demo loop in a PublishingRunner thread; this thread only waits for it."""
    w = Workspace.from_dict(workspace)
    constraint = DemoConstraint()
    constraint.set_mode(MODES[int(shared[IN["mode"]])])
    device = SimulatedOmni()
    hx = min(max(shared[IN["hand_x"]], w.x_min), w.x_max)
    hy = min(max(shared[IN["hand_y"]], w.y_min), w.y_max)
    device.place_tip(hx, hy, w.z_plane)
    loop = ServoLoop(device, constraint, Recorder(keep=False, chunk_samples=1000), SharedHand(shared), w)
    runner = PublishingRunner(loop, shared, constraint)
    gc.collect()
    gc.freeze()                        # the start-up heap is never walked by the cyclic GC again
    runner.start()
    shared[READY] = 1.0
    try:
        runner._thread.join()          # blocked in C, without the GIL, until the stop flag is seen
    finally:
        runner.stop()
        _publish(shared, loop.state, runner.figures())
        shared[READY] = 0.0


def _num(v):
    """JSON-safe float (NaN/inf → None)."""
    v = float(v)
    return v if math.isfinite(v) else None


class LiveDemo:
    """One demo servo process per server, started on demand.

    The loop runs in its own process (multiprocessing, spawn), not only its own thread: the web server's
    threads then never hold the servo loop's GIL, so a busy (or preempted) request handler cannot delay a
    servo step.  Hand, mode and the stop flag go in, the loop state and real-time figures come out through
    one shared float64 array (seqlock-consistent snapshots)."""

    def __init__(self, workspace: Workspace = DEFAULT_WORKSPACE):
        import multiprocessing as mp

        self.workspace = workspace
        self.constraint = DemoConstraint()          # geometry for the page (the process builds its own)
        self._ctx = mp.get_context("spawn")
        self.shared = self._ctx.RawArray("d", SHARED_LEN)
        start = self.constraint.path.points[0]
        self.set_hand(float(start[0]), float(start[1]))
        self.process = None
        self._guard = threading.Lock()
        self._started = False

    @property
    def mode(self) -> str:
        return MODES[int(self.shared[IN["mode"]])]

    def set_mode(self, mode: str) -> None:
        self.shared[IN["mode"]] = float(MODES.index(mode))
        self.constraint.set_mode(mode)

    def set_hand(self, x: float, y: float) -> None:
        self.shared[IN["hand_x"]], self.shared[IN["hand_y"]] = float(x), float(y)

    @property
    def hand_xy(self) -> tuple[float, float]:
        return self.shared[IN["hand_x"]], self.shared[IN["hand_y"]]

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.is_alive() and self.shared[READY] == 1.0

    def start(self, mode: str | None = None, timeout: float = 60.0) -> None:
        with self._guard:
            if mode:
                self.set_mode(mode)
            if self.running:
                return
            sh = self.shared
            sh[IN["stop"]] = 0.0
            sh[READY] = 0.0
            sh[OUT0:SHARED_LEN] = [math.nan] * len(OUT_FIELDS)   # no figures until the process publishes
            self.process = self._ctx.Process(target=_servo_process, args=(sh, self.workspace.to_dict()),
                                             name="aclab-demo-servo", daemon=True)
            self.process.start()
            deadline = time.monotonic() + timeout
            while sh[READY] != 1.0:
                if not self.process.is_alive() or time.monotonic() > deadline:
                    raise RuntimeError("the demo servo process did not start")
                time.sleep(0.02)
            self._started = True

    def stop(self) -> None:
        with self._guard:
            if self.process is None:
                return
            self.shared[IN["stop"]] = 1.0
            self.process.join(5)
            if self.process.is_alive():
                self.process.terminate()
                self.process.join(2)
            self.process = None

    def _read(self) -> dict:
        sh = self.shared
        for _ in range(100):
            s1 = sh[SEQ]
            if int(s1) % 2 == 0:
                vals = sh[OUT0:SHARED_LEN]
                if sh[SEQ] == s1:
                    return dict(zip(OUT_FIELDS, vals))
            time.sleep(0)
        return dict(zip(OUT_FIELDS, sh[OUT0:SHARED_LEN]))

    def snapshot(self) -> dict:
        out = {"running": self.running, "mode": self.mode, "hand_set": list(self.hand_xy)}
        if not self._started:
            return out
        v = self._read()
        out.update({k: _num(v[k]) for k in ("t", "x", "y", "z", "hx", "hy", "fx", "fy", "f", "penetration",
                                             "lag", "m", "q", "dt_real", "lag_p99", "lag_max", "lag_max_t")})
        out.update(xeq=[_num(v["xeq_x"]), _num(v["xeq_y"])], fb=_num(math.hypot(v["fbx"], v["fby"], v["fbz"])),
                   saturated=int(v["saturated"]) if v["saturated"] == v["saturated"] else 0,
                   steps=int(v["steps"]) if v["steps"] == v["steps"] else 0,
                   samples=None if math.isnan(v["samples"]) else int(v["samples"]),
                   misses=None if math.isnan(v["misses"]) else int(v["misses"]),
                   rt_scheduled=bool(v["rt_scheduled"] == 1.0), error="servo loop failed" if v["failed"] == 1.0 else None)
        return out

    def geometry(self) -> dict:
        pts = self.constraint.path.points
        w = self.constraint.wall
        return {"path": pts[::5].tolist() + [pts[-1].tolist()], "tube_radius": TUBE_RADIUS,
                "wall": {"px": w.px, "py": w.py, "nx": w.nx, "ny": w.ny},
                "K": {"tube": TUBE_K, "wall": WALL_K}, "workspace": self.workspace.to_dict(),
                "modes": list(MODES)}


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
    demo.set_mode(body.mode)
    return demo.snapshot()


@router.post("/api/demo/hand")
def set_hand(request: Request, body: HandIn) -> dict:
    demo = get_demo(request.app)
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


@router.websocket("/api/demo/ws")
async def demo_ws(ws: WebSocket) -> None:
    await ws.accept()
    demo = get_demo(ws.app)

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
    demo = getattr(app.state, "demo", None)
    if demo is not None:
        demo.stop()
