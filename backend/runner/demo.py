"""The live device demo's domain part: the simulated Omni in a real-time servo loop with a guidance tube or a
wall (the web routes are backend/api/demo.py).

A guidance tube (a gentle S-curve, r = 4 mm) and a wall (x > 45 mm forbidden) built directly from
device/geometry + device/constraints; `mode` ("tube" | "wall") selects which one is enforced (both at once
would pull the tip back to the tube while it pushes on the wall).  The loop runs in its own process (spawned
on start by backend/runner/servo_process.py, device/loop_runners.py RealTimeRunner inside it) so the web server can
never stall it, not even through the GIL; shared memory carries the hand and mode in and the state out.
"""

from __future__ import annotations

import math
import threading
from typing import Literal

import numpy as np

from backend.runner.servo_job import Builder, ServoJob, ServoSetup
from backend.runner.servo_layout import IN
from backend.runner.servo_process import ServoProcess
from device.constraints import GuidanceConstraint, RegionalConstraint
from device.json_safe import json_safe
from device.recorder import Recorder
from device.workspace import DEFAULT_WORKSPACE, Workspace

TUBE_RADIUS = 0.004  # m
TUBE_K, TUBE_D = 800.0, 0.5  # N/m, N·s/m
WALL_X = 0.045  # m, forbidden region x > WALL_X
WALL_K, WALL_D = 800.0, 0.5
HAND_RANGE = 0.25  # m, accepted |x|, |y| (clamped to the workspace by the loop)
Mode = Literal["tube", "wall"]


def demo_path() -> np.ndarray:
    """Dense S-curve from (−80, −35) mm to (20, −35) mm, 0.2 mm spacing."""
    x = np.linspace(-0.080, 0.020, 501)
    y = -0.035 + 0.012 * np.sin(2 * np.pi * (x + 0.080) / 0.100)
    return np.column_stack([x, y])


class DemoConstraint:
    """The demo's tube or wall, whichever `mode` selects (the loop calls force() per sample)."""

    def __init__(self) -> None:
        from device.geometry import Polyline, Wall  # lazy: numba, not at server start-up

        self.path = Polyline(demo_path())
        self.wall = Wall(WALL_X, 0.0, 1.0, 0.0)
        self.tube = GuidanceConstraint(self.path, TUBE_RADIUS, TUBE_K, TUBE_D)
        self.regional = RegionalConstraint([self.wall], WALL_K, WALL_D)
        self.regional.active = 0
        self.mode: str = "tube"
        self._active: GuidanceConstraint | RegionalConstraint = self.tube
        for c in (self.tube, self.regional):  # first calls load numba kernels: do it now, not mid-run
            c.force(0.0, -0.035, 0.0, 0.0)

    def set_mode(self, mode: str) -> None:
        self._active = self.tube if mode == "tube" else self.regional
        self.mode = mode

    def force(self, x, y, vx, vy):
        return self._active.force(x, y, vx, vy)


MODES = ("tube", "wall")


def build_demo_loop(shared, job: ServoJob, hand) -> ServoSetup:
    """Servo-process builder (Builder.DEMO): the demo loop, the tip at rest under the hand; mode changes are
    polled."""
    from device.loop import ServoLoop  # the servo child's imports (the server never builds a loop)
    from device.omni import SimulatedOmni

    w = job.workspace
    constraint = DemoConstraint()
    constraint.set_mode(MODES[int(shared[IN["select"]])])
    device = SimulatedOmni()
    hx, hy = min(max(hand.x, w.x_min), w.x_max), min(max(hand.y, w.y_min), w.y_max)
    device.place_tip(hx, hy, w.z_plane)
    loop = ServoLoop(device, constraint, Recorder(keep=False, chunk_samples=1000), hand, w)

    def poll(sh) -> None:
        mode = MODES[int(sh[IN["select"]])]
        if mode != constraint.mode:
            constraint.set_mode(mode)

    return ServoSetup(loop, poll=poll)


class LiveDemo:
    """One demo servo process per server, started on demand (backend/runner/servo_process.py).

    The loop runs in its own process (multiprocessing, spawn), not only its own thread: the web server's
    threads then never hold the servo loop's GIL, so a busy (or preempted) request handler cannot delay a
    servo step.  Hand and mode go in, the loop state and real-time figures come out through one shared
    float64 array (seqlock-consistent snapshots)."""

    def __init__(self, workspace: Workspace = DEFAULT_WORKSPACE):
        self.workspace = workspace
        self.constraint = DemoConstraint()  # geometry for the page (the process builds its own)
        start = self.constraint.path.points[0]
        self._hand = (float(start[0]), float(start[1]))
        self.servo: ServoProcess | None = None
        self._guard = threading.Lock()

    @property
    def mode(self) -> str:
        return self.constraint.mode

    def set_mode(self, mode: str) -> None:
        self.constraint.set_mode(mode)
        servo = self.servo
        if servo is not None:
            servo.set_input("select", MODES.index(mode))

    def set_hand(self, x: float, y: float) -> None:
        self._hand = (float(x), float(y))
        servo = self.servo
        if servo is not None:
            servo.set_hand(x, y)

    @property
    def hand_xy(self) -> tuple[float, float]:
        return self._hand

    @property
    def running(self) -> bool:
        return self.servo is not None and self.servo.running

    def start(self, mode: str | None = None, timeout: float = 60.0) -> None:
        with self._guard:
            if mode:
                self.set_mode(mode)
            if self.running:
                return
            servo = ServoProcess(name="aclab-demo-servo")
            servo.set_hand(*self._hand)
            servo.set_input("select", MODES.index(self.mode))
            self.servo = servo
            try:
                servo.run(ServoJob(Builder.DEMO, self.workspace), timeout)
            except RuntimeError as exc:
                servo.stop()
                raise RuntimeError("the demo servo process did not start") from exc

    def stop(self) -> None:
        with self._guard:
            if self.servo is not None and self.servo.alive:
                self.servo.stop()

    def snapshot(self) -> dict:
        out = {"running": self.running, "mode": self.mode, "hand_set": list(self.hand_xy)}
        if self.servo is None:
            return out
        v = self.servo.read()
        out.update(
            {
                k: json_safe(v[k])
                for k in (
                    "t",
                    "x",
                    "y",
                    "z",
                    "hx",
                    "hy",
                    "fx",
                    "fy",
                    "f",
                    "penetration",
                    "lag",
                    "m",
                    "q",
                    "dt_real",
                    "lag_p99",
                    "lag_max",
                    "lag_max_t",
                )
            }
        )
        out.update(
            xeq=[json_safe(v["xeq_x"]), json_safe(v["xeq_y"])],
            fb=json_safe(math.hypot(v["fbx"], v["fby"], v["fbz"])),
            saturated=int(v["saturated"]) if v["saturated"] == v["saturated"] else 0,
            steps=int(v["steps"]) if v["steps"] == v["steps"] else 0,
            samples=None if math.isnan(v["samples"]) else int(v["samples"]),
            misses=None if math.isnan(v["misses"]) else int(v["misses"]),
            rt_scheduled=bool(v["rt_scheduled"] == 1.0),
            error="servo loop failed" if v["failed"] == 1.0 else None,
        )
        return out

    def geometry(self) -> dict:
        pts = self.constraint.path.points
        w = self.constraint.wall
        return {
            "path": pts[::5].tolist() + [pts[-1].tolist()],
            "tube_radius": TUBE_RADIUS,
            "wall": {"px": w.px, "py": w.py, "nx": w.nx, "ny": w.ny},
            "K": {"tube": TUBE_K, "wall": WALL_K},
            "workspace": self.workspace.to_dict(),
            "modes": list(MODES),
        }
