"""A 1 kHz servo loop in its own process, so the web server (and its GIL) can never stall it.

Used by the live demo (backend/runner/demo.py) and the mouse trials (trial_run.py).  The parent creates a
`ServoProcess` (multiprocessing *spawn* context: a fresh interpreter, no inherited threads or locks); the child
imports, optionally runs a warm-up function (first numba/pinocchio calls are slow), then waits on a pipe for
one job `(builder, description)`: `builder` is "module:function", `description` a picklable dict (task spec,
workspace, start, trial id …).  The builder returns a `ServoSetup` (the ServoLoop, its task flow, a `poll`
called with the shared array every publication, a `finish(status, figures)` called once after the loop
stopped).  The child runs device/loop_runners.py RealTimeRunner (SCHED_FIFO where allowed) with a `Publisher` as its
`on_step` hook, which from the servo thread itself, every PUBLISH_EVERY samples:
  * publishes the latest LoopState, the flow state (phase, active target, hold progress, done) and the hand
    sample's acknowledgement — real-time figures (the loop's, and the builder's own such as the trial's
    input health) every FIGURES_EVERY samples — into one shared float64 array
    under a seqlock (counter odd while writing; readers retry until they see the same even count twice);
  * stops when the parent asks (`stop` input = status code), when the flow is done, or when the parent died
    (os.getppid() changed: even a SIGKILLed server leaves no orphan loop running).
The hand comes in through the same array (written by the server's pointer/demo handlers, own seqlock).
The array's layout is declared once, as the structured dtype LAYOUT (one named float64 per field; SLOT
gives each field's index).  While idle the child blocks on the pipe, which reports EOF when the parent
dies; an exception in the child (warm-up, builder, loop, finish) goes back over the same pipe as its
formatted traceback and the parent logs it (`collect_errors`, called by stop and by a failed wait).
One job per process: after it the child exits (the next trial takes a fresh, already warm process from
`WarmPool`).
"""

from __future__ import annotations

import gc
import importlib
import logging
import math
import multiprocessing as mp
import os
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from device.contract import Phase
from device.loop import ServoLoop
from device.loop_runners import RealTimeRunner
from device.loop_state import LoopState

log = logging.getLogger("aclab.servo")

# shared-memory layout: one float64 record, declared once --------------------------------------------------
IN_FIELDS = ("hand_lock", "hand_x", "hand_y", "hand_seq", "hand_client_t", "select", "stop")
STATE_FIELDS = (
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
    "xeq_x",
    "xeq_y",
    "fbx",
    "fby",
    "fbz",
    "saturated",
    "lag",
    "steps",
    "phase",
    "element",
    "active_target",
    "hold",
    "done",
    "ack_seq",
    "ack_client_t",
)  # published every PUBLISH_EVERY samples, in this order
LOOP_FIGURES = ("samples", "misses", "m", "q", "dt_real", "lag_p99", "lag_max", "lag_max_t", "rt_scheduled")
# the trial's input health as the servo process itself measures it (input_health.GuardedHand.live), live
INPUT_FIGURES = ("in_rate_median", "in_rate_p5", "in_gap_max", "in_holds", "in_jumps")
FIGURE_FIELDS = (*LOOP_FIGURES, *INPUT_FIGURES)
OUT_FIELDS = (*STATE_FIELDS, *FIGURE_FIELDS, "failed", "written", "write_failed", "final_status")
# seq: output seqlock counter (odd while the servo process writes); ready: 0 starting, 0.5 warm and waiting
# for a job, 1 loop running, 2 ended
LAYOUT = np.dtype([(name, np.float64) for name in (*IN_FIELDS, "seq", "ready", *OUT_FIELDS)])
SLOT: dict[str, int] = {name: LAYOUT.fields[name][1] // 8 for name in LAYOUT.names}  # float64 index
IN = {n: SLOT[n] for n in IN_FIELDS}
OUT = {n: SLOT[n] for n in OUT_FIELDS}
SEQ, READY, OUT0 = SLOT["seq"], SLOT["ready"], SLOT[OUT_FIELDS[0]]
SHARED_LEN = len(LAYOUT.names)
N_STATE = len(STATE_FIELDS)
HAND_LOCK, HAND_X, HAND_Y, HAND_SEQ, HAND_CLIENT_T = (SLOT[n] for n in IN_FIELDS[:5])
assert SLOT[STATE_FIELDS[-1]] == OUT0 + N_STATE - 1 and LAYOUT.itemsize == 8 * SHARED_LEN
PUBLISH_EVERY = 5  # samples between state publications (5 ms)
FIGURES_EVERY = 200  # samples between real-time-figure publications (0.2 s)
WARM, RUNNING, ENDED = 0.5, 1.0, 2.0
STATUSES = ("completed", "interrupted", "aborted")  # stop / final_status codes 1, 2, 3
MAX_TRACEBACK = 32_000  # characters of a child traceback carried to the parent


def status_code(status: str) -> float:
    return float(STATUSES.index(status) + 1)


def status_name(code: float) -> str | None:
    return STATUSES[int(code) - 1] if code == code and 1 <= code <= len(STATUSES) else None


class ServoChildError(RuntimeError):
    """An exception raised in the servo process; its text is the child's formatted traceback."""


@dataclass
class ServoSetup:
    """What a builder returns: the loop to run and the child-side hooks."""

    loop: ServoLoop
    flow: object | None = None
    poll: Callable[[object], None] | None = None  # (shared) → None, every publication
    finish: Callable[[str, dict], dict] | None = None  # (status, figures) → extra outputs
    figures: Callable[[float], dict] | None = None  # (t) → figures of the builder's own (INPUT_FIGURES)


# child side ---------------------------------------------------------------------------------------------
class SharedHand:
    """HandInput reading the latest hand sample from shared memory (intent 0: a mouse or the demo page).

    A torn read (the server writing meanwhile) keeps the previous sample; `seq`/`client_t` are the client's
    sequence number and timestamp of the sample in use, published back as the acknowledgement."""

    def __init__(self, shared):
        self.shared = shared
        self.x, self.y = shared[HAND_X], shared[HAND_Y]
        self.seq, self.client_t = shared[HAND_SEQ], shared[HAND_CLIENT_T]

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        sh = self.shared
        lock = sh[HAND_LOCK]
        if int(lock) % 2 == 0:
            x, y, seq, ct = sh[HAND_X], sh[HAND_Y], sh[HAND_SEQ], sh[HAND_CLIENT_T]
            if sh[HAND_LOCK] == lock:
                self.x, self.y, self.seq, self.client_t = x, y, seq, ct
        return self.x, self.y, 0


def _publish(shared, st: LoopState, flow_state: tuple, ack: tuple, fig: dict | None) -> None:
    shared[SEQ] += 1
    shared[OUT0 : OUT0 + N_STATE] = (
        st.t,
        st.x,
        st.y,
        st.z,
        st.hx,
        st.hy,
        st.fx,
        st.fy,
        st.f,
        st.penetration,
        st.xeq_x,
        st.xeq_y,
        st.fbx,
        st.fby,
        st.fbz,
        st.saturated,
        st.lag,
        st.steps,
        *flow_state,
        *ack,
    )
    if fig is not None:
        for k in FIGURE_FIELDS:
            v = fig.get(k)
            shared[OUT[k]] = math.nan if v is None else float(v)
        shared[OUT["failed"]] = 1.0 if fig.get("error") else 0.0
    shared[SEQ] += 1


class Publisher:
    """The servo process's RealTimeRunner `on_step` hook: publishes from the servo thread itself (no second
    Python thread competes for the GIL on the loop's behalf) and stops the loop on the stop input, on the
    flow's DONE, or when the parent died."""

    def __init__(self, setup: ServoSetup, shared, hand: SharedHand):
        self.setup, self.shared, self.hand = setup, shared, hand
        self._parent = os.getppid()
        self._phase, self._phase_since = -1, 0.0
        self.orphaned = False

    def flow_state(self, st: LoopState) -> tuple[float, float, float, float, float]:
        """(phase, element, active target, hold progress 0…1, done) of the latest sample."""
        flow = self.setup.flow
        if st.phase != self._phase:
            self._phase, self._phase_since = st.phase, st.t
        hold = 0.0
        if flow is not None and st.phase == Phase.HOLD:
            hold_s = float(getattr(flow, "hold_time", 3.0)) or 1.0
            hold = min(1.0, (st.t - self._phase_since) / hold_s)
        active = float(getattr(flow, "active_target", -1)) if flow is not None else -1.0
        return float(st.phase), float(st.element), active, hold, 1.0 if st.done else 0.0

    def publish(self, st: LoopState, fig: dict | None) -> None:
        if fig is not None and self.setup.figures is not None:
            fig = {**fig, **self.setup.figures(st.t)}
        _publish(self.shared, st, self.flow_state(st), (self.hand.seq, self.hand.client_t), fig)

    def on_step(self, runner: RealTimeRunner) -> bool:
        n = runner.n
        if n % PUBLISH_EVERY:
            return False
        sh = self.shared
        if self.setup.poll is not None:
            self.setup.poll(sh)
        st = runner.loop.state
        self.publish(st, runner.figures_unlocked() if n % FIGURES_EVERY == 0 else None)
        if n == PUBLISH_EVERY:
            sh[READY] = RUNNING
        if os.getppid() != self._parent:
            self.orphaned = True
            return True  # the server died (even by SIGKILL): stop within 5 ms
        return sh[IN["stop"]] != 0.0 or st.done


def _resolve(ref: str) -> Callable:
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(module), name)


def _report(conn, where: str, exc: BaseException | None = None) -> None:
    """Send `exc` (default: the exception being handled) as its formatted traceback to the parent, which
    logs it (ServoProcess.collect_errors)."""
    tb = "".join(traceback.format_exception(exc)) if exc is not None else traceback.format_exc()
    text = f"{where}:\n{tb}"[-MAX_TRACEBACK:]
    try:
        conn.send(("error", text))
    except (OSError, ValueError):  # the parent is gone: nobody to tell
        pass


def _run_job(shared, conn, builder: str, description: dict) -> None:
    hand = SharedHand(shared)
    setup = _resolve(builder)(shared, description, hand)
    publisher = Publisher(setup, shared, hand)
    runner = RealTimeRunner(setup.loop, on_step=publisher.on_step)
    gc.collect()  # only what the builder made: the rest is frozen
    gc.freeze()
    runner.start()
    try:
        runner.join()  # blocked in C, without the GIL, until the loop stops
    finally:
        runner.stop()
        fig = runner.figures()
        if runner.error is not None:
            _report(conn, "servo loop", runner.error)
        status = "completed" if setup.loop.state.done else status_name(shared[IN["stop"]]) or "interrupted"
        extra = {}
        if setup.finish is not None:
            try:
                extra = setup.finish(status, fig) or {}
            except Exception:  # the parent logs it and ends the trial row itself
                _report(conn, f"finish({status!r})")
                extra = {"write_failed": 1.0}
                status = None
        publisher.publish(setup.loop.state, fig)
        for k, v in extra.items():
            shared[OUT[k]] = float(v)
        if status is not None:
            shared[OUT["final_status"]] = status_code(status)
        shared[READY] = ENDED


def _child_main(shared, conn, warm_up: str | None) -> None:
    """Servo process main: warm up, wait for one job, run it to its end, finish it, publish, exit."""
    try:
        if warm_up:
            _resolve(warm_up)()
    except Exception:
        _report(conn, f"warm-up {warm_up}")
        raise
    gc.collect()
    gc.freeze()  # the start-up heap is never walked by the cyclic GC again
    shared[READY] = WARM
    try:
        builder, description = conn.recv()  # EOFError when the parent dies first
    except (EOFError, OSError):
        return
    try:
        _run_job(shared, conn, builder, description)
    except Exception:
        _report(conn, f"job {builder}")
        raise


# parent side --------------------------------------------------------------------------------------------
class ServoProcess:
    """Parent-side handle of one servo process: spawn, hand in, one job, snapshots out, stop."""

    def __init__(self, warm_up: str | None = None, name: str = "aclab-servo"):
        ctx = mp.get_context("spawn")
        self.shared = ctx.RawArray("d", SHARED_LEN)
        self.shared[OUT0:SHARED_LEN] = [math.nan] * len(OUT_FIELDS)  # nothing published yet
        self._hand_lock = threading.Lock()
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_child_main, args=(self.shared, child, warm_up), name=name, daemon=True)
        self.process.start()
        child.close()  # only the child holds its end: EOF there when we die
        self.started_job = False
        self.child_errors: list[str] = []

    def collect_errors(self) -> list[str]:
        """Log (with the child's traceback) every error the child reported since the last call."""
        new = []
        try:
            while self._conn.poll():
                kind, text = self._conn.recv()
                if kind == "error":
                    new.append(str(text))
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

    def run(self, builder: str, description: dict, timeout: float = 60.0) -> None:
        """Send the job and return once the loop runs (its first state is published)."""
        self.started_job = True
        self._conn.send((builder, description))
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

    def __init__(self, warm_up: str, name: str = "aclab-servo"):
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

    def take(self, timeout: float = 60.0) -> ServoProcess:
        """The warm spare (waiting for its warm-up if needed); a new spare starts warming at once."""
        with self._lock:
            proc = self._spare if self._spare is not None and self._spare.alive else None
            self._spare = ServoProcess(self.warm_up, self.name)
        if proc is None:
            proc = ServoProcess(self.warm_up, self.name)
        proc.wait_warm(timeout)
        return proc

    def close(self) -> None:
        with self._lock:
            spare, self._spare = self._spare, None
        if spare is not None:
            spare.stop()
