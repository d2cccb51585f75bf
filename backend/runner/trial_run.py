"""One mouse-driven trial: the simulated Omni's servo loop in real time, recorded into the store.

Wiring (docs/contracts.md): PointerHand (HandInput) → ServoLoop(SimulatedOmni, constraint, Recorder, flow)
run by RealTimeRunner in its own thread; Recorder's sink = ChunkWriter.put (a queue) → writer thread →
the store's TrialWriter.  Nothing here runs inside the 1 kHz step except the Recorder sink (an enqueue)
and PointerHand.hand (a locked read of four floats).

`snapshot()` turns the latest LoopState into a small dict for the view, the subject page and the console;
it is called from those threads, never from the servo thread.
"""
from __future__ import annotations

import threading
import time

from backend.runner.chunk_writer import ChunkWriter
from backend.runner.pointer_hand import PointerHand
from device.workspace import Workspace



class TrialRun:
    """A running trial; `done` turns True when the task flow reports DONE."""

    def __init__(self, task, kind: str, workspace: Workspace, hand: PointerHand, write_chunk,
                 start_end: int = 0):
        from backend.runner import device_link

        self.kind = kind
        self.task = task
        self.ws = workspace
        self.hand = hand
        self.writer = ChunkWriter(write_chunk)
        self.start_end = start_end
        self.loop, self.runner, self.flow, self.recorder = device_link.build(
            task, kind, workspace, hand, self.writer.put, start_end)
        self._phase_since: dict = {}
        self._stopped = threading.Event()
        self.figures_cache: dict = {}

    def start(self) -> None:
        self.runner.start()

    @property
    def done(self) -> bool:
        return bool(getattr(self.flow, "done", False))

    def stop(self) -> dict:
        """Stop the loop, flush the recorder, drain the writer; returns the real-time figures."""
        if self._stopped.is_set():
            return self.figures_cache
        self._stopped.set()
        self.runner.stop()
        self.recorder.flush()
        self.writer.close()
        try:
            self.figures_cache = dict(self.runner.figures())
        except Exception:  # too few samples for a fit
            self.figures_cache = {}
        return self.figures_cache

    def figures(self) -> dict:
        if self._stopped.is_set():
            return self.figures_cache
        try:
            return dict(self.runner.figures())
        except Exception:
            return {}

    def snapshot(self) -> dict:
        st = self.loop.state
        from backend.runner import device_link

        phase = int(st.phase)
        now = time.monotonic()
        if self._phase_since.get("phase") != phase:
            self._phase_since = {"phase": phase, "since": now}
        hold = 0.0
        if device_link.is_hold_phase(phase):
            hold_s = float(getattr(self.flow, "hold_time", 3.0)) or 1.0
            hold = min(1.0, (now - self._phase_since["since"]) / hold_s)
        return {
            "t": float(st.t), "x": float(st.x), "y": float(st.y), "hx": float(st.hx), "hy": float(st.hy),
            "f": float(st.f), "fx": float(st.fx), "fy": float(st.fy), "pen": float(st.penetration),
            "phase": phase, "phase_name": device_link.phase_name(phase),
            "active_target": int(getattr(self.flow, "active_target", -1)) if self.kind == "target" else -1,
            "hold": hold, "lag": float(st.lag),
            "ack_seq": self.hand.applied_seq, "ack_client_t": self.hand.applied_client_t,
        }
