"""A 1 kHz servo loop in its own process, so the web server (and its GIL) can never stall it.

Used by the live demo (backend/runner/demo.py) and the mouse trials (trial_run.py).  The parent creates a
`ServoProcess` (multiprocessing *spawn* context: a fresh interpreter, no inherited threads or locks) whose
child (backend/runner/servo_child.py) warms up, then waits on a pipe for one job (a frozen ServoJob,
backend/runner/servo_job.py) and runs it under RealTimeRunner; the parent hands the hand sample in and reads snapshots out through one
shared float64 array (layout and seqlocks: backend/runner/servo_layout.py).  While idle the child blocks on
the pipe, which reports EOF when the parent dies (a second, one-way pipe, `stream`, carries the trial's
sample chunks back when a builder forwards them: the LSL outlet); an exception in the child (warm-up, builder, loop,
finish) goes back over the same pipe as its formatted traceback and the parent logs it (`collect_errors`,
called by stop and by a failed wait).
One job per process: after it the child exits (the next trial takes a fresh, already warm process from
`WarmPool`).
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import threading
import time
from collections.abc import Callable

from backend.runner.servo_child import _child_main
from backend.runner.servo_job import ServoJob
from backend.runner.servo_layout import (
    ENDED,
    HAND_CLIENT_T,
    HAND_LOCK,
    HAND_SEQ,
    HAND_X,
    HAND_Y,
    IN,
    OUT0,
    OUT_FIELDS,
    READY,
    RUNNING,
    SEQ,
    SHARED_LEN,
    WARM,
    status_code,
)

log = logging.getLogger("aclab.servo")


class ServoChildError(RuntimeError):
    """An exception raised in the servo process; its text is the child's formatted traceback."""


class ServoProcess:
    """Parent-side handle of one servo process: spawn, hand in, one job, snapshots out, stop."""

    def __init__(self, warm_up: Callable[[], None] | None = None, name: str = "aclab-servo"):
        ctx = mp.get_context("spawn")
        self.shared = ctx.RawArray("d", SHARED_LEN)
        self.shared[OUT0:SHARED_LEN] = [math.nan] * len(OUT_FIELDS)  # nothing published yet
        self._hand_lock = threading.Lock()
        self._conn, child = ctx.Pipe()
        # one-way stream of the trial's chunks to this process (the LSL outlet, backend/runner/lsl_outlet.py)
        self.stream, child_stream = ctx.Pipe(duplex=False)
        self.process = ctx.Process(
            target=_child_main, args=(self.shared, child, warm_up, child_stream), name=name, daemon=True
        )
        self.process.start()
        child.close()  # only the child holds its end: EOF there when we die
        child_stream.close()
        self.started_job = False
        self.child_errors: list[str] = []
        self.child_end: dict | None = None  # the trial row's end the child could not store (servo_child)

    def collect_errors(self) -> list[str]:
        """Log (with the child's traceback) every error the child reported since the last call."""
        new = []
        try:
            while self._conn.poll():
                kind, text = self._conn.recv()
                if kind == "error":
                    new.append(str(text))
                elif kind == "end" and isinstance(text, dict):
                    self.child_end = text
        except (EOFError, OSError):
            pass  # the child closed its end (it exited)
        for text in new:
            log.error("servo process %s failed", self.process.name, exc_info=ServoChildError(text))
        self.child_errors.extend(new)
        return new

    @property
    def alive(self) -> bool:
        return self.process.is_alive()

    @property
    def warm(self) -> bool:
        return self.shared[READY] >= WARM

    @property
    def running(self) -> bool:
        return self.alive and self.shared[READY] == RUNNING

    @property
    def ended(self) -> bool:
        return self.shared[READY] == ENDED or (self.started_job and not self.alive)

    def wait_warm(self, timeout: float = 60.0) -> None:
        self._wait(lambda: self.warm, timeout, "did not warm up")

    def _wait(self, pred, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            if not self.alive or time.monotonic() > deadline:
                self.collect_errors()
                raise RuntimeError(f"servo process {self.process.name}: {what}")
            time.sleep(0.002)

    def run(self, job: ServoJob, timeout: float = 60.0) -> None:
        """Send the job and return once the loop runs (its first state is published)."""
        self.started_job = True
        self._conn.send(job)
        self._wait(lambda: self.shared[READY] == RUNNING, timeout, "the servo loop did not start")

    def set_hand(self, x: float, y: float, seq: float = -1.0, client_t: float = 0.0) -> None:
        sh = self.shared
        with self._hand_lock:
            sh[HAND_LOCK] += 1
            sh[HAND_X], sh[HAND_Y] = float(x), float(y)
            sh[HAND_SEQ], sh[HAND_CLIENT_T] = float(seq), float(client_t)
            sh[HAND_LOCK] += 1

    def set_input(self, name: str, value: float) -> None:
        self.shared[IN[name]] = float(value)

    def read(self) -> dict:
        """A consistent snapshot of the published outputs (NaN: not published yet)."""
        sh = self.shared
        for _ in range(1000):
            s1 = sh[SEQ]
            if int(s1) % 2 == 0:
                vals = sh[OUT0:SHARED_LEN]
                if sh[SEQ] == s1:
                    return dict(zip(OUT_FIELDS, vals))
            time.sleep(0)
        return dict(zip(OUT_FIELDS, sh[OUT0:SHARED_LEN]))

    def stop(self, status: str = "interrupted", timeout: float = 10.0) -> dict:
        """Ask the loop to stop (the child finishes with `status` unless the flow was done), wait, read."""
        if not self.started_job:  # idle (maybe still warming up): nothing to finish
            self.collect_errors()
            self._conn.close()
            self.process.terminate()
            self.process.join(2)
            return self.read()
        if self.shared[READY] != ENDED:
            self.shared[IN["stop"]] = status_code(status)
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(2)
        self.collect_errors()
        return self.read()


class WarmPool:
    """Keeps one warm, idle servo process ready so a trial starts within milliseconds, not seconds."""

    def __init__(self, warm_up: Callable[[], None], name: str = "aclab-servo"):
        self.warm_up, self.name = warm_up, name
        self._lock = threading.Lock()
        self._spare: ServoProcess | None = None

    def prime(self, wait: float | None = None) -> None:
        """Start the spare warming (if there is none); with `wait`, block up to that many s until warm."""
        with self._lock:
            if self._spare is None or not self._spare.alive:
                self._spare = ServoProcess(self.warm_up, self.name)
            spare = self._spare
        if wait:
            try:
                spare.wait_warm(wait)
            except RuntimeError:
                pass  # take() tries again (and reports) when a trial needs one

    def ready(self) -> bool:
        """Whether a warm spare is waiting (a trial would start within milliseconds)."""
        spare = self._spare
        return spare is not None and spare.alive and spare.warm

    def state(self) -> str:
        """ "warm" (a spare is ready), "warming" (one is warming up) or "cold" (none started: ACLAB_SERVO_PREWARM=0
        and no trial yet, so the next trial waits for a warm-up)."""
        spare = self._spare
        if spare is None or not spare.alive:
            return "cold"
        return "warm" if spare.warm else "warming"

    def take(self, timeout: float = 60.0) -> ServoProcess:
        """The warm spare (waiting for its warm-up if needed).  The next spare is not started here but by
        the next `prime()` — the live session calls it when the trial ends — so the seconds of a fresh
        interpreter's imports and kernel loads never compete with a running trial (and the subject's
        page) for the cores."""
        with self._lock:
            proc = self._spare if self._spare is not None and self._spare.alive else None
            self._spare = None
        if proc is None:
            proc = ServoProcess(self.warm_up, self.name)
        proc.wait_warm(timeout)
        return proc

    def close(self) -> None:
        with self._lock:
            spare, self._spare = self._spare, None
        if spare is not None:
            spare.stop()
