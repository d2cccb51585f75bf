"""The child side of a servo process (backend/runner/servo_process.py): one job, run to its end.

`_child_main` imports, optionally runs a warm-up function (first numba/pinocchio calls are slow), then waits
on a pipe for one job, a frozen ServoJob (backend/runner/servo_job.py: its `Builder` member, the workspace,
and for a trial the task spec, store, trial id …).  The builder the job names returns a `ServoSetup` (the
ServoLoop, its task flow, a `poll` called with the shared array every publication, a `finish(status,
figures)` called once after the loop stopped).  The child runs device/loop_runners.py RealTimeRunner (SCHED_FIFO where allowed) with a
`Publisher` as its `on_step` hook, which from the servo thread itself, every PUBLISH_EVERY samples:
  * publishes the latest LoopState, the flow state (phase, active target, hold progress, done) and the hand
    sample's acknowledgement — real-time figures (the loop's, and the builder's own such as the trial's
    input health) every FIGURES_EVERY samples — into the shared array (backend/runner/servo_layout.py)
    under its seqlock;
  * stops when the parent asks (`stop` input = status code), when the flow is done, or when the parent died
    (os.getppid() changed: even a SIGKILLed server leaves no orphan loop running).
The hand comes in through the same array (`SharedHand`).  An exception in the child (warm-up, builder,
loop, finish) goes back over the pipe as its formatted traceback (`_report`); a `finish` whose exception
carries `end` (the trial row's end the store refused, device_link) sends it too, as ("end", dict).
"""

from __future__ import annotations

import gc
import math
import os
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING

from backend.runner.servo_job import ServoJob, ServoSetup
from backend.runner.servo_layout import (
    ADAPTIVE_FIELDS,
    ENDED,
    FIGURE_FIELDS,
    FIGURES_EVERY,
    HAND_CLIENT_T,
    HAND_LOCK,
    HAND_SEQ,
    HAND_X,
    HAND_Y,
    IN,
    MAX_TRACEBACK,
    N_STATE,
    OUT,
    OUT0,
    PUBLISH_EVERY,
    READY,
    RUNNING,
    SEQ,
    WARM,
    status_code,
    status_name,
)
from device.contract import Phase

if TYPE_CHECKING:  # the server imports this module for `_child_main` only: the loop (numba) loads in the child
    from device.loop_runners import RealTimeRunner
    from device.loop_state import LoopState

ORPHANED = "its server stopped while it ran (the servo process found itself orphaned)"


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


_ADAPTIVE_SLOTS = tuple(OUT[k] for k in ADAPTIVE_FIELDS)


def _publish(shared, st: LoopState, flow_state: tuple, ack: tuple, fig: dict | None, live: tuple = ()) -> None:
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
    for slot, v in zip(_ADAPTIVE_SLOTS, live, strict=False):
        shared[slot] = float(v)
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
            hold = min(1.0, (st.t - self._phase_since) / (flow.hold_time or 1.0))
        active = float(flow.active_target) if flow is not None else -1.0
        return float(st.phase), float(st.element), active, hold, 1.0 if st.done else 0.0

    def publish(self, st: LoopState, fig: dict | None) -> None:
        if fig is not None and self.setup.figures is not None:
            fig = {**fig, **self.setup.figures(st.t)}
        live = self.setup.live() if self.setup.live is not None else ()
        _publish(self.shared, st, self.flow_state(st), (self.hand.seq, self.hand.client_t), fig, live)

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


def _report(conn, where: str, exc: BaseException | None = None) -> None:
    """Send `exc` (default: the exception being handled) as its formatted traceback to the parent, which
    logs it (ServoProcess.collect_errors)."""
    tb = "".join(traceback.format_exception(exc)) if exc is not None else traceback.format_exc()
    text = f"{where}:\n{tb}"[-MAX_TRACEBACK:]
    try:
        conn.send(("error", text))
    except (OSError, ValueError):  # the parent is gone: nobody to tell
        pass


def _send(conn, kind: str, payload) -> None:
    if payload is None:
        return
    try:
        conn.send((kind, payload))
    except (OSError, ValueError):  # the parent is gone
        pass


def _run_job(shared, conn, job: ServoJob) -> None:
    from device.loop_runners import RealTimeRunner  # the child's own import (see TYPE_CHECKING above)

    hand = SharedHand(shared)
    setup = job.build(shared, hand)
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
        final: str | None = status  # None: the finish hook failed, the parent ends the trial row
        if publisher.orphaned:  # the trial's end reason, for the builder's finish (the only non-figure key)
            fig = {**fig, "end_reason": ORPHANED}
        extra = {}
        if setup.finish is not None:
            try:
                extra = setup.finish(status, fig) or {}
            except Exception as exc:  # the parent logs it and ends the trial row itself
                _report(conn, f"finish({status!r})")
                _send(conn, "end", getattr(exc, "end", None))  # the end the store refused, for the parent
                extra = {"write_failed": 1.0}
                final = None
        publisher.publish(setup.loop.state, fig)
        for k, v in extra.items():
            shared[OUT[k]] = float(v)
        if final is not None:
            shared[OUT["final_status"]] = status_code(final)
        shared[READY] = ENDED


STREAM = None  # the write end of ServoProcess.stream in this child (a builder may forward chunks on it)


def _child_main(shared, conn, warm_up: Callable[[], None] | None, stream=None) -> None:
    """Servo process main: warm up, wait for one job, run it to its end, finish it, publish, exit."""
    global STREAM
    STREAM = stream
    try:
        if warm_up is not None:
            warm_up()
    except Exception:
        _report(conn, f"warm-up {getattr(warm_up, '__qualname__', warm_up)}")
        raise
    gc.collect()
    gc.freeze()  # the start-up heap is never walked by the cyclic GC again
    shared[READY] = WARM
    try:
        job = conn.recv()  # EOFError when the parent dies first
    except (EOFError, OSError):
        return
    try:
        _run_job(shared, conn, job)
    except Exception:
        _report(conn, f"job {job.builder}")
        raise
