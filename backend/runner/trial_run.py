"""One mouse-driven trial: the simulated Omni's servo loop in real time, in its own process, recorded into
the store.

Wiring (docs/contracts.md): the pointer websocket → PointerHand (validation, clamping, arrival rate) →
mirrored into the servo process's shared memory → SharedHand (HandInput) → ServoLoop(SimulatedOmni,
constraint, Recorder, flow) run by RealTimeRunner in a spawned process (backend/runner/servo_process.py,
its TrialJob built by the live session: backend/runner/servo_job.py, builder device_link.build_trial).  The child records through its own TrialWriter and ends the trial row;
the server only opens the row and, should the child die without ending it, marks it.

`snapshot()` turns the latest published state (never the 1 kHz loop itself) into a small dict for the view,
the subject page and the console.
"""

from __future__ import annotations

import math
import time

from backend.db.store_errors import kind_of
from backend.runner import device_link
from backend.runner.pointer_hand import PointerHand, split_ack
from backend.runner.servo_job import TrialJob
from backend.runner.servo_layout import ADAPTIVE_FIELDS, FIGURE_FIELDS, status_name
from backend.runner.servo_process import ServoProcess
from device.contract import TaskKind
from device.json_safe import json_safe

# the child drains a slow store first: its drain and finish, plus a write in flight in each (10 s busy timeout)
STOP_TIMEOUT_S = device_link.DRAIN_S + device_link.FINISH_S + 30.0


class TrialRun:
    """A running trial; `done` turns True when the task flow reports DONE (the child then ends the trial)."""

    def __init__(self, servo: ServoProcess, job: TrialJob, hand: PointerHand, writer):
        self.servo, self.job, self.hand, self.writer = servo, job, hand, writer
        self.kind: TaskKind = job.spec.kind
        self.reconnects_at_start = hand.reconnects  # what the trial's own input record counts from
        self.frames_at_start = dict(hand.frames)
        self.result: dict | None = None
        self.write_error: str | None = None
        self.unended: dict | None = None  # the row's end (finish keywords) that neither the child nor we stored

    def start(self) -> None:
        """Hand over the hand input, start the loop; returns once it runs."""
        self.hand.attach(self.servo.set_hand)
        self.servo.run(self.job)
        self.t_start = time.monotonic()

    def age(self) -> float:
        """Seconds since the loop started."""
        return time.monotonic() - getattr(self, "t_start", time.monotonic())

    @property
    def done(self) -> bool:
        """The task flow reached DONE (published by the servo process)."""
        return self.servo.read()["done"] == 1.0

    @property
    def failed(self) -> bool:
        """The servo process ended without the flow being done (it crashed or was killed)."""
        return self.servo.ended and not self.done

    @property
    def store_full(self) -> bool:
        """The child's write path found the store's disk full (its latest published figures)."""
        return self.servo.read()["st_full"] == 1.0

    def stop(self, status: str) -> dict:
        """Stop the loop (the child drains the recorder and ends the trial with `status`, or "completed" if
        the flow was done); returns {status, figures, n_samples}.  A child that died without ending the
        trial row leaves it to us; if the store refuses that too, `unended` keeps the status for the caller
        to write later (backend/runner/deferred.py)."""
        if self.result is not None:
            return self.result
        self.hand.attach(None)
        out = self.servo.stop(status, timeout=STOP_TIMEOUT_S)
        final = status_name(out["final_status"])
        if final is None:  # the child's own end (with its quality record), or just the status
            end = dict(self.servo.child_end or {"status": status})
            final = end["status"]
            try:
                self.writer.finish(**end)
            except Exception as exc:
                if kind_of(exc) is None:
                    raise
                self.unended = end
        lost = out["st_lost"]
        if out["write_failed"] == 1.0 or not math.isfinite(out["written"]):
            n = f"{int(lost)} samples" if math.isfinite(lost) and lost > 0 else "some samples"
            self.write_error = f"{n} could not be stored (the trial's quality record says why)"
        self.result = {
            "status": final,
            "figures": self._figures(out),
            "n_samples": int(out["written"]) if math.isfinite(out["written"]) else 0,
        }
        return self.result

    @staticmethod
    def _figures(v: dict) -> dict:
        fig = {k: json_safe(v[k]) for k in FIGURE_FIELDS}
        for k in ("samples", "misses", "in_holds", "in_jumps", "st_backlog", "st_lost", "st_spilled"):
            fig[k] = int(fig[k]) if fig[k] is not None else None
        fig["rt_scheduled"] = v["rt_scheduled"] == 1.0
        fig["error"] = "servo loop failed" if v["failed"] == 1.0 else None
        return fig

    def figures(self) -> dict:
        """Real-time figures as last published (every 0.2 s)."""
        if self.result is not None:
            return self.result["figures"]
        return self._figures(self.servo.read())

    def snapshot(self) -> dict:
        v = self.servo.read()
        if not math.isfinite(v["t"]):
            x, y = self.hand.position()
            return {"x": x, "y": y, "hx": x, "hy": y, "f": 0.0, "pen": 0.0, "active_target": -1}
        phase = int(v["phase"])
        ack_epoch, ack_seq = split_ack(v["ack_seq"])
        return {
            "t": v["t"],
            "x": v["x"],
            "y": v["y"],
            "hx": v["hx"],
            "hy": v["hy"],
            "f": v["f"],
            "fx": v["fx"],
            "fy": v["fy"],
            "pen": v["penetration"],
            "phase": phase,
            "phase_name": device_link.phase_name(phase),
            "active_target": int(v["active_target"]) if self.kind is TaskKind.TARGET else -1,
            "hold": v["hold"],
            "lag": v["lag"],
            "ack_epoch": ack_epoch,
            "ack_seq": ack_seq,
            "ack_client_t": v["ack_client_t"],
            "adaptive": self._adaptive(v),
        }

    @staticmethod
    def _adaptive(v: dict) -> dict | None:
        """The recogniser's latest score, Γ, decision, scale and p (None in a fixed trial / before any)."""
        if not math.isfinite(v["a_gamma"]) and not math.isinf(v["a_gamma"]):
            return None
        a = {k[2:]: v[k] for k in ADAPTIVE_FIELDS}
        return {
            "score": json_safe(a["score"]),
            "gamma": a["gamma"] if math.isfinite(a["gamma"]) else None,
            "decision": int(a["decision"]) if math.isfinite(a["decision"]) else 0,
            "scale": json_safe(a["scale"]),
            "p": json_safe(a["p"]),
        }
